"""One robot's ROS-free agent: sampled-data gain, watchdog, lost neighbours, unreachable goal, closed loop."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from omniform.config import load_scenario, scenario_from_dict
from omniform.control.gains import formation_gain
from omniform.deploy.ros2.core import AgentCore, AgentSettings
from omniform.deploy.ros2.simcore import SimCore, SimSettings
from omniform.simulation.engine import run_batch


def test_formation_gain_bound() -> None:
    # thesis gain at 5.5 Hz with two unit-weight neighbours: κ / (2 T d) = 5.5 / 4
    assert formation_gain(10.0, 1 / 5.5, 2.0, 1.0) == pytest.approx(1.375)
    assert formation_gain(1.0, 1 / 5.5, 2.0, 1.0) == 1.0  # already small enough
    assert formation_gain(10.0, 1 / 5.5, 2.0, 0.0) == 10.0  # limit off
    # the bound makes the held formation term a contraction: spectral radius of I − T c L ≤ 1
    lap = load_scenario("wall-gap").formation.laplacian()
    c = formation_gain(10.0, 1 / 5.5, 2.0, 1.0)
    eig = np.linalg.eigvalsh(np.eye(4) - (1 / 5.5) * c * lap)
    assert np.all(np.abs(eig) <= 1.0 + 1e-12)
    eig_thesis = np.linalg.eigvalsh(np.eye(4) - (1 / 5.5) * 10.0 * lap)
    assert np.max(np.abs(eig_thesis)) > 1.0  # what the limit prevents


def _loop(
    scenario: object,
    steps_limit: int = 100_000,
    kill: int | None = None,
    kill_t: float = 0.0,
    settings: dict | None = None,
):
    """The agents on the bridge's simulation without DDS: odometry every step, motion broadcasts and
    between-scan commands at 50 Hz (graph neighbours only), scans at the lidar rate."""
    core = SimCore(scenario, SimSettings())
    agents = [AgentCore(scenario, AgentSettings(robot=i, **(settings or {}))) for i in range(core.n)]
    nxt = 0.0
    tick = 0.0
    alive = [True] * core.n
    while not core.done and core.step_count < steps_limit:
        t = core.t
        if kill is not None and t >= kill_t:
            alive[kill] = False
        for i, a in enumerate(agents):
            a.on_odom(core.p[i, 0], core.p[i, 1], core.yaw[i], t, *core.v[i], 0.0)
        if t >= tick - 1e-9:
            tick += 0.02
            rows = [a.motion_rows(t) for a in agents]
            for a in agents:
                for j in a.neighbours:
                    if alive[j]:
                        a.on_motion(rows[j])
        if t >= nxt - 1e-9:
            nxt += core.settings.lidar.period
            r = core.scan()
            for i, a in enumerate(agents):
                if alive[i]:
                    u = a.on_scan(r[i], t)
                    a.advance()
                    core.set_command(i, u[0], u[1], 0.0)
        else:
            for i, a in enumerate(agents):
                u = a.on_tick(t) if alive[i] and abs(t - (tick - 0.02)) < 1e-9 else None
                if u is not None:
                    core.set_command(i, u[0], u[1], 0.0)
        for a in agents:
            for j in a.neighbours:
                if alive[j]:
                    a.on_neighbour_zeta(j, *agents[j].zeta, t, agents[j].halt_level(t))
                    v = agents[j].v_dwa
                    if v is not None:
                        a.on_neighbour_dwa(j, *v)
        core.step()
    return core, agents


def test_lidar_agents_reach_the_goal_without_collision() -> None:
    s = load_scenario("wall-gap")
    core, agents = _loop(s)
    res = core.result()
    assert res["success"], res
    assert res["min_robot_separation"] > 2 * s.robots.radius
    assert res["min_obstacle_clearance"] > 0.3
    assert res["final_formation_error"] <= s.success.formation_tolerance
    assert all(not a.check(core.t)[1] for a in agents)


def test_killed_agent_makes_its_neighbours_stop() -> None:
    s = load_scenario("wall-gap", ["sim.t_max=8"])
    core, agents = _loop(s, kill=0, kill_t=3.0)
    # robots 1 and 2 are robot 0's graph neighbours (edges 0-1, 0-2, 1-3, 2-3)
    for i in (1, 2):
        safe, ws = agents[i].check(core.t)
        assert not safe
        lost = [w for w in ws if w.code == "neighbour_lost"]
        assert lost and "robot 0" in lost[0].message
        assert np.hypot(*core.v[i]) < 1e-9
    # robot 3 hears its halted neighbours and stops as well, instead of driving into them
    safe3, ws3 = agents[3].check(core.t)
    assert not safe3 and [w.code for w in ws3] == ["neighbour_halted"]
    assert np.hypot(*core.v[3]) < 1e-9
    assert core.result()["failure"] != "collision"


def test_stale_odometry_stops_the_robot() -> None:
    s = load_scenario("wall-gap")
    a = AgentCore(s, AgentSettings(robot=0, odom_timeout=0.25))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    scan = np.full(360, np.inf)
    a.on_scan(scan, 0.1)
    u = a.on_scan(scan, 1.0)  # odometry 1 s old
    assert np.all(u == 0.0)
    safe, ws = a.check(1.0)
    assert not safe and "odom_stale" in [w.code for w in ws]


def test_stale_scan_is_reported() -> None:
    s = load_scenario("wall-gap")
    a = AgentCore(s, AgentSettings(robot=0, scan_timeout=0.6))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    a.on_scan(np.full(360, np.inf), 0.0)
    a.on_odom(0.5, -0.5, 0.0, 1.0)
    safe, ws = a.check(1.0)
    assert not safe and ws[0].code == "scan_stale"


def test_goal_slot_inside_an_obstacle_is_unreachable() -> None:
    s = scenario_from_dict(
        {
            "robots": {"start": [[-0.5, 0.0], [0.5, 0.0]]},
            "formation": {"positions": [[-0.5, 0.0], [0.5, 0.0]]},
            "goal": {"position": [3.0, 0.0]},
            "world": {"obstacles": [{"circle": {"center": [3.5, 0.0], "radius": 0.6}}]},
        }
    )
    core = SimCore(s, SimSettings())
    agents = [AgentCore(s, AgentSettings(robot=i)) for i in range(2)]
    for step in range(4):
        r = core.scan()
        for i, a in enumerate(agents):
            a.on_odom(*core.p[i], 0.0, step * 0.2)
            a.on_scan(r[i], step * 0.2)
    codes = [[w.code for w in a.check(0.6)[1]] for a in agents]
    assert "unreachable" in codes[1]  # robot 1's slot (3.5, 0) is the obstacle's centre
    assert "unreachable" not in codes[0]  # robot 0's slot (2.5, 0) is 0.4 m outside it


def test_coordinator_centroid_is_refused() -> None:
    s = load_scenario("wall-gap")
    with pytest.raises(ValueError, match="needs a master"):
        AgentCore(s, AgentSettings(robot=0, centroid="coordinator"))
    with pytest.raises(ValueError, match="robot 7 does not exist"):
        AgentCore(s, AgentSettings(robot=7))


def test_compiled_and_reference_perception_give_the_same_commands() -> None:
    # the reference agents drive the robots; shadow agents with the compiled perception get exactly
    # the same scans, odometry and neighbour broadcasts and must answer with the same commands
    s = load_scenario("wall-gap", ["sim.t_max=12"])
    core = SimCore(s, SimSettings())
    ref = [AgentCore(s, AgentSettings(robot=i, perception="reference")) for i in range(core.n)]
    fast = [AgentCore(s, AgentSettings(robot=i, perception="fast")) for i in range(core.n)]
    nxt = 0.0
    scans = 0
    moving = 0
    while not core.done:
        t = core.t
        for i in range(core.n):
            for a in (ref[i], fast[i]):
                a.on_odom(core.p[i, 0], core.p[i, 1], core.yaw[i], t, *core.v[i], 0.0)
        if t >= nxt - 1e-9:
            nxt += core.settings.lidar.period
            r = core.scan()
            for i in range(core.n):
                u_ref = ref[i].on_scan(r[i], t)
                u_fast = fast[i].on_scan(r[i], t)
                np.testing.assert_allclose(u_fast, u_ref, atol=1e-9, rtol=0)
                np.testing.assert_array_equal(fast[i].neighbour_states, ref[i].neighbour_states)
                assert fast[i].unreachable == ref[i].unreachable
                ref[i].advance()
                fast[i].advance()
                core.set_command(i, u_ref[0], u_ref[1], 0.0)
                scans += 1
                moving += bool(np.hypot(*u_ref) > 0.05)
            for i in range(core.n):
                for j in ref[i].neighbours:
                    for a in (ref[i], fast[i]):
                        a.on_neighbour_zeta(j, *ref[j].zeta, t, ref[j].halt_level(t))
        core.step()
    assert scans >= 4 * 60 and moving > scans // 2  # the formation drove through the gap meanwhile
    assert core.result()["min_obstacle_clearance"] < 1.0  # and passed the walls


def test_unknown_perception_is_refused() -> None:
    s = load_scenario("wall-gap")
    with pytest.raises(ValueError, match="perception must be one of fast, reference"):
        AgentCore(s, AgentSettings(robot=0, perception="gpu"))


_FIRST_SCAN = """
import json, sys, time
import numpy as np
from omniform.config import load_scenario
from omniform.deploy.ros2.core import AgentCore, AgentSettings
from omniform.deploy.ros2.simcore import SimCore, SimSettings
from omniform.simulation.engine import run_batch
s = load_scenario("wall-gap")
a = AgentCore(s, AgentSettings(robot=0))
if sys.argv[1] == "warm":
    a.warm_up()
r = SimCore(s, SimSettings()).scan()[0]
a.on_odom(*s.robots.start[0], 0.0, 0.0)
c0 = time.process_time()
a.on_scan(r, 0.0)
first = time.process_time() - c0
c0 = time.process_time()
a.on_scan(r, 0.01)
print(json.dumps([first, time.process_time() - c0]))
"""


def test_warm_up_makes_the_first_scan_as_fast_as_the_next() -> None:
    # a fresh process, as the node starts: without the warm-up the first scan pays for loading the
    # compiled code (and for compiling it, without a cache); the node warms up before subscribing
    runs = {}
    for mode in ("cold", "warm"):
        out = subprocess.run([sys.executable, "-c", _FIRST_SCAN, mode], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[-2000:]
        runs[mode] = json.loads(out.stdout.strip().splitlines()[-1])
    first, second = runs["warm"]
    assert first < 0.1 and second < 0.1, runs  # CPU seconds: milliseconds, not a compilation
    assert runs["cold"][0] > 5 * first, runs


def test_dwa_agents_reach_the_goal_on_their_own_observations() -> None:
    # controller.type dwa robot by robot (control/dwa_agent.py): own scan, odometry, the relayed
    # odometry and the graph neighbours' broadcast DWA velocities; the stepped engine's DWA in lidar
    # mode is the second method (same scenario, same lidar model, all robots in one process)
    s = load_scenario("exp2-two-obstacles", ["sensing.mode=lidar", "controller.type=dwa"])
    sim = run_batch(s, engine="stepper").results[0]
    core, agents = _loop(s)
    r = core.result()
    assert sim.success and r["success"], r
    assert r["collided_robots"] == [] and r["min_obstacle_clearance"] > 0.1
    assert r["formation_rmse"] < 0.02 and r["final_formation_error"] <= s.success.formation_tolerance
    # DWA drives at its own speed, not the reference's: both reach the goal 8 m away in 20-35 s
    # (23.6 s and 24.0 s with the DWA changes for waypoint goals, docs/controller.md; 32 s before)
    assert 20.0 < r["time_to_goal"] < 35.0 and 20.0 < sim.time_to_goal < 35.0
    st = agents[0].status(core.t)
    assert st["controller"] == "dwa" and st["v_dwa"] is not None and st["warnings"] == []
    assert all(a.agent.decisions > 100 for a in agents)  # a DWA decision every controller.dwa.period


def test_unknown_controller_is_a_clear_error() -> None:
    base = [sys.executable, "-m", "omniform.cli.main", "ros"]
    for args in (["agent", "--robot", "0", "--scenario", "wall-gap"], ["launch", "wall-gap"]):
        out = subprocess.run(
            [*base, *args, "--set", "controller.type=mpc"], capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 2 and "controller.type" in out.stderr, out.stderr
        assert "Traceback" not in out.stderr


def test_motion_broadcast_gives_the_simulators_formation_error() -> None:
    # exp2's 0.8 m square at 5.5 Hz: with a command per scan only, the formation gain must be cut to
    # the sampled-data bound (1.375 /s) and the formation bends around the obstacles; with commands at
    # 50 Hz from scans moved by the relayed odometry the agents match the stepped engine's lidar mode
    s = load_scenario("exp2-two-obstacles", ["sensing.mode=lidar"])
    sim = run_batch(s).results[0]
    core, agents = _loop(s)
    held, held_agents = _loop(s, settings={"control_rate": 0})
    r, r_held = core.result(), held.result()
    assert r["success"] and r_held["success"]
    # bound for 50 Hz with 20 ms of link latency allowed, d_i = 2
    assert agents[0].agent.c_f == pytest.approx(1 / (2 * (0.02 + 0.02) * 2))
    assert held_agents[0].agent.c_f == pytest.approx(5.5 / 4)  # bound for 5.5 Hz
    assert r["formation_rmse"] <= 1.25 * sim.formation_rmse + 1e-3
    assert r["formation_rmse"] < r_held["formation_rmse"] / 3
    assert abs(r["time_to_goal"] - sim.time_to_goal) < 1.0


def test_motion_rows_are_relayed_over_graph_neighbours_only() -> None:
    s = load_scenario("wall-gap")  # edges 0-1, 0-2, 1-3, 2-3: robot 3 is two hops from robot 0
    a = [AgentCore(s, AgentSettings(robot=i)) for i in range(4)]
    for i, ag in enumerate(a):
        ag.on_odom(float(i), 10.0 * i, 0.0, 1.0, 0.1 * i, 0.0, 0.0)
    assert a[0].motion_rows(1.0).shape == (1, 7)  # its own row only: nothing heard yet
    for _ in range(2):  # two rounds of broadcasts between graph neighbours
        rows = [ag.motion_rows(1.0) for ag in a]
        for ag in a:
            for j in ag.neighbours:
                ag.on_motion(rows[j])
    got = {int(r[0]): r for r in a[0].motion_rows(1.0)}
    assert sorted(got) == [0, 1, 2, 3]
    np.testing.assert_allclose(got[3][1:], [1.0, 3.0, 30.0, 0.0, 0.3, 0.0])
    # positions at a later time are extrapolated with the relayed velocity, at most odom_timeout
    others = a[0]._others_at(1.1)
    np.testing.assert_allclose(others[2], [3.0 + 0.3 * 0.1, 30.0])
    # a stale row does not replace a newer one; rows about oneself, NaN rows and unknown robots are ignored
    a[0].on_motion(np.array([[3, 0.5, 9.0, 9.0, 0.0, 0.0, 0.0], [0, 2.0, 5.0, 5.0, 0, 0, 0],
                             [1, np.nan, 0, 0, 0, 0, 0], [9, 2.0, 0, 0, 0, 0, 0]]))
    np.testing.assert_allclose(a[0].heard_motion[3, :3], [1.0, 3.0, 30.0])
    assert np.isnan(a[0].heard_motion[0]).all()
    np.testing.assert_allclose(a[0].heard_motion[1, :3], [1.0, 1.0, 10.0])
    with pytest.raises(ValueError, match=r"motion rows must be \(R, 7\)"):
        a[0].on_motion(np.zeros((2, 3)))
    # too old to use: after motion_timeout a relayed pose moves nothing
    assert np.isnan(a[0]._others_at(1.0 + 0.6)).all()


def test_bad_agent_settings_are_refused() -> None:
    s = load_scenario("wall-gap")
    with pytest.raises(ValueError, match="control_rate must be a non-negative finite number"):
        AgentCore(s, AgentSettings(robot=0, control_rate=-1.0))
    with pytest.raises(ValueError, match="motion_timeout must be a positive finite number"):
        AgentCore(s, AgentSettings(robot=0, motion_timeout=float("nan")))
