"""A robot that dies: the rewiring rule, detection after max_age, the team's hold, the survivors
reaching the goal in their part of the formation, and both engines driving it the same."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario, scenario_from_dict
from omniform.simulation.engine import run_batch

FAST = ["controller.safety.enabled=false"]


def _line(edges: list[list[int]], fail: int, at: float = 4.0) -> dict:
    return {
        "robots": {"start": [[0, 0], [0, 1], [0, 2], [0, 3]][: 1 + max(max(e) for e in edges)]},
        "formation": {
            "positions": [[0, 0], [0, 1], [0, 2], [0, 3]][: 1 + max(max(e) for e in edges)],
            "edges": edges,
        },
        "goal": {"position": [6, 1]},
        "sim": {"t_max": 60},
        "controller": {"safety": {"enabled": False}},
        "comms": {"failures": [{"robot": fail, "at": at}]},
    }


@pytest.mark.parametrize(
    ("edges", "dead", "added"),
    [
        ([[0, 1], [1, 2]], 1, [(0, 2, 1)]),  # a path cut in the middle: its ends are joined
        ([[0, 1], [0, 2], [0, 3]], 0, [(1, 2, 0), (2, 3, 0)]),  # a star's centre: its leaves chained
        ([[0, 1], [1, 2], [2, 0]], 0, []),  # a cycle stays connected: nothing added
    ],
)
def test_the_rewiring_rule_adds_a_chain_only_when_the_graph_splits(edges, dead, added) -> None:
    from omniform.comms.plan import rewire_edges

    assert rewire_edges(scenario_from_dict(_line(edges, dead))) == added
    hexagon = load_scenario("hexagon-field", ["comms.failures=[{robot: 0, at: 10}]"])
    assert rewire_edges(hexagon) == []  # ring + diagonals without robot 0 is still connected


def test_a_path_whose_middle_dies_is_rejoined_and_its_ends_keep_their_offset() -> None:
    s = scenario_from_dict(_line([[0, 1], [1, 2]], 1))
    r = run_batch(s, episodes=1, log_episodes=(0,))
    e = r.results[0]
    assert e.success, e.failure
    assert e.extras["robots_failed"] == [1] and e.extras["robots_declared_dead"] == 1
    # declared once nothing was heard for max_age (0.5 s) after the last message (sent at 3.99 s)
    assert 3.99 + 0.5 < e.extras["rewired_at"] <= 3.99 + 0.5 + 0.011
    p = r.trajectories[0].positions[-1]
    # the survivors' relative position is the desired one, p*_2 − p*_0 = (0, 2), within 5 cm
    assert np.hypot(*(p[2] - p[0] - [0, 2])) < 0.05
    # and the centroid judged is where the whole line's would be: mean(p_i + p*_cen − p*_i) at the goal
    est = np.mean([p[0] + [0, 1], p[2] + [0, -1]], axis=0)
    assert np.hypot(*(est - [6, 1])) <= s.goal.tolerance


def test_the_dead_robot_stops_where_it_is_and_the_team_holds_while_it_rewires() -> None:
    s = load_scenario("hexagon-field", [*FAST, "comms.failures=[{robot: 0, at: 10}]", "sim.log_every=1"])
    r = run_batch(s, episodes=1, log_episodes=(0,))
    tr = r.trajectories[0]
    e = r.results[0]
    assert e.success, e.failure
    t_re = e.extras["rewired_at"]
    k0 = round(10.0 / 0.01)
    cmd = np.hypot(tr.commands[..., 0], tr.commands[..., 1])
    assert (cmd[k0:, 0] == 0).all()  # no command from the dead robot ...
    still = np.hypot(*(tr.positions[-1, 0] - tr.positions[k0 + 200, 0]))
    assert still == 0.0  # ... which stopped (the actuator brakes it within 2 s) and stays
    k_re = round(t_re / 0.01)
    assert (cmd[k_re : k_re + 100] == 0).all()  # everyone holds for rewire_hold = 1 s
    assert cmd[k_re + 100 :, 1:].max() > 0.1  # then carries on


def test_kernel_and_stepped_engine_drive_the_same_failure_and_losses() -> None:
    s = load_scenario(
        "hexagon-field", [*FAST, "comms.failures=[{robot: 2, at: 8}]", "comms.loss=0.2", "comms.delay=0.1"]
    )
    a = run_batch(s, episodes=2, engine="kernel", log_episodes=(0,))
    b = run_batch(s, episodes=2, engine="stepper", log_episodes=(0,))
    for x, y in zip(a.results, b.results, strict=True):
        assert x.success == y.success and x.end_time == y.end_time
        assert x.formation_rmse == y.formation_rmse
        assert x.extras["messages_lost"] == y.extras["messages_lost"]
        assert x.extras["rewired_at"] == y.extras["rewired_at"]
    np.testing.assert_array_equal(a.trajectories[0].positions, b.trajectories[0].positions)


def test_comms_that_change_nothing_leave_every_trajectory_bit_identical() -> None:
    # a failure after the run ends switches every link on without any loss or delay
    off = load_scenario("hexagon-field", FAST)
    on = load_scenario("hexagon-field", [*FAST, "comms.failures=[{robot: 0, at: 500}]"])
    for engine in ("kernel", "stepper"):
        a = run_batch(off, episodes=2, engine=engine, log_episodes=(0, 1))
        b = run_batch(on, episodes=2, engine=engine, log_episodes=(0, 1))
        for x, y in zip(a.results, b.results, strict=True):
            assert x.formation_rmse == y.formation_rmse and x.end_time == y.end_time
            assert y.extras["messages_lost"] == 0 and y.extras["rewired_at"] is None
        for e in (0, 1):
            np.testing.assert_array_equal(a.trajectories[e].positions, b.trajectories[e].positions)
            np.testing.assert_array_equal(a.trajectories[e].zeta, b.trajectories[e].zeta)


def test_a_payloads_edge_rows_read_the_velocities_the_links_hold() -> None:
    # the safety filter's edge bound (a payload on top) uses each neighbour's velocity as it
    # broadcasts it: with links that change nothing that is the velocity it has, so the run is the
    # run without comms, to the bit; with 100 ms of delay it is an older one and the run differs,
    # yet the plate stays on
    base = ["sim.t_max=20"]
    off = load_scenario("exp2-plate", base)
    same = load_scenario("exp2-plate", [*base, "comms.failures=[{robot: 0, at: 500}]"])
    late = load_scenario("exp2-plate", [*base, "comms.delay=0.1"])
    for engine in ("kernel", "stepper"):
        a = run_batch(off, episodes=1, engine=engine, log_episodes=(0,))
        b = run_batch(same, episodes=1, engine=engine, log_episodes=(0,))
        np.testing.assert_array_equal(a.trajectories[0].positions, b.trajectories[0].positions)
    c = run_batch(late, episodes=1, engine="kernel", log_episodes=(0,))
    assert not np.array_equal(a.trajectories[0].positions, c.trajectories[0].positions)
    assert c.results[0].extras["payload_dropped"] is False
