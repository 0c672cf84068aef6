"""The scenario's comms loss and delay on what a ROS 2 agent hears (deploy/ros2/link_faults.py),
by hand and against the binomial and the Gilbert–Elliott chain's closed forms; and the agents on
the bridge's simulation with 20 % loss and 100 ms delay."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.config.comms import CommsConfig
from omniform.deploy.ros2.link_faults import LinkFaults


def test_no_comms_delivers_at_once() -> None:
    f = LinkFaults(CommsConfig(), 0, 0)
    got: list[int] = []
    f.offer(("zeta", 1), 3.0, lambda: got.append(1))
    assert not f.on and got == [1] and f.status() is None


def test_delay_holds_a_message_until_its_time() -> None:
    f = LinkFaults(CommsConfig(delay=0.1), 0, 0)
    got: list[str] = []
    f.offer(("zeta", 1), 1.0, lambda: got.append("a"))
    f.offer(("zeta", 1), 1.02, lambda: got.append("b"))
    f.release(1.099)
    assert got == [] and f.held == 2
    f.release(1.1)
    assert got == ["a"]
    f.release(1.2)
    assert got == ["a", "b"] and f.status() == {"heard": 2, "lost": 0, "held": 0}


def test_bernoulli_loss_rate_within_the_binomial_band() -> None:
    f = LinkFaults(CommsConfig(loss=0.2), 3, 7)
    n = 20_000
    for k in range(n):
        f.offer(("zeta", k % 3), float(k), lambda: None)
    sd = math.sqrt(n * 0.2 * 0.8)
    assert abs(f.lost - 0.2 * n) < 4 * sd


def test_bursty_loss_has_the_chains_rate_and_mean_run() -> None:
    # Gilbert–Elliott with loss 0.2 and burst 4: stationary rate 0.2, mean run of losses 4 messages
    f = LinkFaults(CommsConfig(loss=0.2, burst=4), 0, 1)
    runs, run, n = [], 0, 40_000
    for k in range(n):
        before = f.lost
        f.offer(("zeta", 1), float(k), lambda: None)
        if f.lost > before:
            run += 1
        elif run:
            runs.append(run)
            run = 0
    assert f.lost / n == pytest.approx(0.2, abs=0.02)
    assert sum(runs) / len(runs) == pytest.approx(4.0, rel=0.1)


def test_agents_on_the_bridge_carry_on_with_loss_and_delay() -> None:
    from tests.deploy.test_agent_core import _loop

    s = load_scenario("exp2-two-obstacles", ["comms.loss=0.2", "comms.delay=0.1"])
    sim, agents = _loop(s)
    res = sim.result()
    assert res.success, res.failure
    st = [a.status(sim.t)["comms"] for a in agents]
    heard = sum(c["heard"] for c in st)
    lost = sum(c["lost"] for c in st)
    assert heard > 1000 and abs(lost / heard - 0.2) < 4 * math.sqrt(0.2 * 0.8 / heard)


def test_a_failed_robot_falls_silent_from_its_time_even_for_messages_on_their_way() -> None:
    f = LinkFaults(CommsConfig(delay=0.1, failures=[{"robot": 2, "at": 5.0}]), 0, 0)
    got: list[str] = []
    f.offer(("zeta", 2), 4.95, lambda: got.append("sent before, due after"))
    f.offer(("zeta", 1), 4.95, lambda: got.append("robot 1"))
    f.offer(("zeta", 2), 5.0, lambda: got.append("sent after"))
    f.release(5.1)
    assert got == ["robot 1"] and f.dead(2, 5.0) and not f.dead(2, 4.99) and not f.dead(1, 99.0)
    assert f.status() == {"heard": 2, "lost": 0, "held": 0, "silenced": 2}


def test_agents_on_the_bridge_rewire_after_a_comms_failure() -> None:
    # the path 0-1-3-2 loses robot 1 at 3 s: robot 0 would be cut off, the rule adds 0-3
    from tests.deploy.test_agent_core import _loop

    s = load_scenario(
        "wall-gap",
        ["sim.t_max=40", "formation.edges=[[0,1],[1,3],[3,2]]", "comms.failures=[{robot: 1, at: 3.0}]"],
    )
    sim, agents = _loop(s)
    res = sim.result()
    assert res.success, res  # judged on the survivors (edges 3-2 and, from 3 s, 0-3)
    assert res.final_formation_error < 0.05 and res.extras["collided_robots"] == []
    assert agents[1].silent(3.0) and not agents[1].silent(2.99)
    assert agents[0].neighbours == [3] and sorted(agents[3].neighbours) == [0, 2]
    for i in (0, 2, 3):
        t, by = agents[i].team.dead[1]
        assert 3.99 <= t <= 4.05 and by in (0, 3)  # robot 1's neighbours, 1 s after its last ζ
        assert agents[i].team.added() == [(0, 3, 1)]
    # robot 0 and 3 hold the diagonal 0-3 at its desired offset p*_3 − p*_0 = (−1, 1)
    d = sim.position[3] - sim.position[0]
    assert np.hypot(*(d - (-1.0, 1.0))) < 0.05
    # robot 1's body stayed where it braked: a static obstacle
    assert np.hypot(*sim.velocity[1]) == 0.0 and sim.position[1][0] < 4.0
