"""One robot's ROS-free agent: sampled-data gain, watchdog, lost neighbours, unreachable goal, closed loop."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pytest

from omniform.config import load_scenario, scenario_from_dict
from omniform.config.comms import CommsConfig
from omniform.control.gains import formation_gain
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.core import AgentCore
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
    on_scan: Callable[[BridgeSim, list[AgentCore]], None] | None = None,
    on_step: Callable[[BridgeSim, list[AgentCore]], None] | None = None,
) -> tuple[BridgeSim, list[AgentCore]]:
    """The agents on the bridge's simulation without DDS: odometry every step, motion and ``dead``
    broadcasts and between-scan commands at 50 Hz (graph neighbours only, as they are at the
    time), scans at the lidar rate; ``on_scan`` is called after the agents answered each scan,
    ``on_step`` after every step. ``kill`` stops robot ``kill``'s agent at ``kill_t`` (a process
    death: nothing more from it) and the bridge judges the run on the survivors from then
    (``comms.failures`` of the bridge's scenario only); an agent whose own scenario fails it
    (``comms.failures``) falls silent by itself (``AgentCore.silent``)."""
    bridge_s = scenario
    if kill is not None:
        bridge_s = scenario.model_copy(  # type: ignore[attr-defined]
            update={"comms": CommsConfig(failures=[{"robot": kill, "at": kill_t}])}
        )
    sim = BridgeSim(bridge_s)
    agents = [AgentCore(scenario, AgentSettings(robot=i, **(settings or {}))) for i in range(sim.n)]
    tick = 0.0
    alive = [True] * sim.n
    while not sim.done and sim.step_index < steps_limit:
        t = sim.t
        if kill is not None and t >= kill_t:
            alive[kill] = False
        alive = [alive[i] and not a.silent(t) for i, a in enumerate(agents)]
        scanned = sim.observe()
        p, v, yaw, wz = sim.odometry()
        for i, a in enumerate(agents):
            c, s = np.cos(yaw[i]), np.sin(yaw[i])  # the twist in the body frame, as a base driver gives it
            vx, vy = c * v[i, 0] + s * v[i, 1], -s * v[i, 0] + c * v[i, 1]
            a.on_odom(p[i, 0], p[i, 1], yaw[i], t, vx, vy, wz[i])
        if t >= tick - 1e-9:
            tick += 0.02
            rows = [a.motion_rows(t) for a in agents]
            dead = [a.dead_rows() for a in agents]
            for a in agents:
                for j in list(a.neighbours):
                    if alive[j]:
                        a.on_motion(rows[j])
                        if len(dead[j]):
                            a.on_neighbour_dead(j, dead[j], t)
        if scanned:
            for i, a in enumerate(agents):
                if alive[i]:
                    u = a.on_scan(sim.scans.ranges[i], t)
                    a.advance()
                    sim.set_command(i, u[0], u[1], 0.0)
            if on_scan is not None:
                on_scan(sim, agents)
        else:
            for i, a in enumerate(agents):
                u = a.on_tick(t) if alive[i] and abs(t - (tick - 0.02)) < 1e-9 else None
                if u is not None:
                    sim.set_command(i, u[0], u[1], 0.0)
        for a in agents:
            for j in list(a.neighbours):
                if alive[j]:
                    a.on_neighbour_zeta(j, *agents[j].zeta, t, agents[j].halt_level(t))
                    v_dwa = agents[j].v_dwa
                    if v_dwa is not None:
                        a.on_neighbour_dwa(j, *v_dwa)
        sim.act()
        if on_step is not None:
            on_step(sim, agents)
    return sim, agents


def test_lidar_agents_reach_the_goal_without_collision() -> None:
    s = load_scenario("wall-gap")
    sim, agents = _loop(s)
    res = sim.result()
    assert res.success, res
    assert res.extras["collided_robots"] == []
    assert res.min_robot_separation > 2 * s.robots.radius
    assert res.min_obstacle_clearance is not None and res.min_obstacle_clearance > 0.3
    assert res.final_formation_error <= s.success.formation_tolerance
    assert all(not a.check(sim.t)[1] for a in agents)
    st = agents[0].status(sim.t)  # the gain it uses, which the bridge collects into the summary
    assert st["c_f"] == pytest.approx(6.25) and st["loop_period_s"] == pytest.approx(0.04)


def test_killed_agent_the_team_stops_holds_and_carries_on_to_the_goal() -> None:
    # wall-gap's cycle 0-1, 0-2, 1-3, 2-3 without robot 0 is the path 1-3-2: still connected, so
    # the rule adds no edge; robots 1 and 2 keep one neighbour each
    s = load_scenario("wall-gap", ["sim.t_max=40"])
    seen: dict[str, float] = {}

    def watch(sim: BridgeSim, agents: list[AgentCore]) -> None:
        t = sim.t
        codes = {w.code for a in agents[1:] for w in a.check(t)[1]}
        speed = np.hypot(sim.velocity[1:, 0], sim.velocity[1:, 1])
        if "rewiring" in codes:
            seen.setdefault("hold_from", t)
            seen["hold_to"] = t
            assert speed.max() < 0.75  # braking, never faster
        if "hold_to" in seen and speed.max() < 1e-3:
            seen.setdefault("still", t)
        if "still" in seen and speed.max() > 0.02:
            seen.setdefault("moving", t)
        # the hold is the only stop: nobody waits for the dead robot, nobody for a neighbour's hold
        assert not codes & {"neighbour_lost", "neighbour_halted"}, (t, codes)

    sim, agents = _loop(s, kill=0, kill_t=3.0, on_step=watch)
    res = sim.result()
    # the survivors reach the goal in the reduced formation (the bridge scores them, as the simulators)
    assert res.success, res
    assert res.final_formation_error < 0.05 and res.extras["collided_robots"] == []
    for i in (1, 2, 3):
        team = agents[i].team
        t_dead, by = team.dead[0]
        # robot 0's last ζ came at 2.99 s: its neighbours 1 and 2 declare it 1 s (neighbour_timeout) later
        assert 3.99 <= t_dead <= 4.05 and by in (1, 2)
        assert team.rewired_at is not None and abs(team.rewired_at - t_dead) < 0.05
        assert 0 not in agents[i].neighbours
    assert agents[1].neighbours == [3] and agents[2].neighbours == [3] and agents[3].neighbours == [1, 2]
    assert agents[1].team.added() == []
    # the team stood still for the hold (comms.rewire_hold = 1 s) and moved again after it
    assert 3.99 <= seen["hold_from"] <= 4.1 and 4.95 <= seen["hold_to"] <= 5.1
    # moving again with the first scan after the hold (5.5 Hz) and the actuator's deadzone
    assert seen["still"] < seen["moving"] and 5.0 <= seen["moving"] < 5.5
    assert all(w.code != "rewiring" for w in agents[3].check(sim.t)[1])


def test_dwa_agent_keeps_waiting_for_a_silent_neighbour() -> None:
    # the DWA has no reduced formation: a silent neighbour stops the robot until it is heard again
    s = load_scenario("wall-gap", ["controller.type=dwa"])
    a = AgentCore(s, AgentSettings(robot=1))
    scan = np.full(360, 2.0)
    a.on_odom(0.5, 0.5, 0.0, 0.0)
    a.on_neighbour_zeta(0, 0.0, 0.0, 0.1)
    a.on_neighbour_zeta(3, 0.0, 0.0, 0.1)
    a.on_scan(scan, 0.1)
    a.on_neighbour_zeta(3, 0.0, 0.0, 1.5)
    a.on_odom(0.5, 0.5, 0.0, 1.5)
    a.on_scan(scan, 1.5)
    safe, ws = a.check(1.5)
    assert not safe and [w.code for w in ws] == ["neighbour_lost"] and not a.team.dead
    a.on_neighbour_zeta(0, 0.0, 0.0, 1.6)
    a.on_odom(0.5, 0.5, 0.0, 1.6)
    a.on_scan(scan, 1.6)
    assert a.check(1.6) == (True, [])


def test_stale_odometry_stops_the_robot() -> None:
    s = load_scenario("wall-gap")
    a = AgentCore(s, AgentSettings(robot=0, odom_timeout=0.25))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    scan = np.full(360, 2.0)  # a round wall 2 m away: a usable scan (an all-inf one is ``blind``)
    a.on_scan(scan, 0.1)
    u = a.on_scan(scan, 1.0)  # odometry 1 s old
    assert np.all(u == 0.0)
    safe, ws = a.check(1.0)
    assert not safe and "odom_stale" in [w.code for w in ws]


def test_stale_scan_is_reported() -> None:
    s = load_scenario("wall-gap")
    a = AgentCore(s, AgentSettings(robot=0, scan_timeout=0.6))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    a.on_scan(np.full(360, 2.0), 0.0)
    a.on_odom(0.5, -0.5, 0.0, 1.0)
    safe, ws = a.check(1.0)
    assert not safe and [w.code for w in ws] == ["scan_stale"]
    assert "USB/power" in ws[0].message  # no scan at all: the cable, power or driver


def test_goal_slot_inside_an_obstacle_is_unreachable() -> None:
    s = scenario_from_dict(
        {
            "robots": {"start": [[-0.5, 0.0], [0.5, 0.0]]},
            "formation": {"positions": [[-0.5, 0.0], [0.5, 0.0]]},
            # a goal this loose lets the scenario pass the loader's feasibility check: the agents'
            # lidar test is what is tested here
            "goal": {"position": [3.0, 0.0], "tolerance": 1.0},
            "world": {"obstacles": [{"circle": {"center": [3.5, 0.0], "radius": 0.6}}]},
            "sensing": {"lidar": {"rate_hz": 5.0}},
        }
    )
    sim = BridgeSim(s)
    agents = [AgentCore(s, AgentSettings(robot=i)) for i in range(2)]
    scans = 0
    while scans < 4:  # four scans, at t = 0, 0.2, 0.4, 0.6, of robots standing still
        if sim.observe():
            scans += 1
            for i, a in enumerate(agents):
                a.on_odom(*sim.position[i], 0.0, sim.t)
                a.on_scan(sim.scans.ranges[i], sim.t)
        sim.act()
    codes = [[w.code for w in a.check(0.6)[1]] for a in agents]
    assert "unreachable" in codes[1]  # robot 1's slot (3.5, 0) is the obstacle's centre
    assert "unreachable" not in codes[0]  # robot 0's slot (2.5, 0) is 0.4 m outside it


def test_coordinator_centroid_is_refused() -> None:
    s = load_scenario("wall-gap")
    with pytest.raises(ValueError, match="needs a master"):
        AgentCore(s, AgentSettings(robot=0, centroid="coordinator"))
    with pytest.raises(ValueError, match="robot 7 does not exist"):
        AgentCore(s, AgentSettings(robot=7))


def test_agents_track_their_teammates_within_centimetres() -> None:
    # every agent's compiled perception against the ground truth at each of its scans, while the
    # formation drives through the wall gap: each teammate tracked (not LOST) and its estimated
    # p_j − p_i within centimetres of the true one
    s = load_scenario("wall-gap", ["sim.t_max=12"])
    errors: list[float] = []
    lost = [0]
    moving = [0]

    def check(sim: BridgeSim, agents: list[AgentCore]) -> None:
        p = sim.position
        for i, a in enumerate(agents):
            true = p[a.others] - p[i]
            lost[0] += int((~a.scan.valid).sum())
            errors.extend(np.hypot(*(a.scan.rel - true)[a.scan.valid].T))
            moving[0] += bool(np.hypot(*a.loop.u) > 0.05)

    sim, _ = _loop(s, on_scan=check)
    scans = len(errors) + lost[0]
    assert scans >= 4 * 3 * 60 and moving[0] > 4 * 60 // 2  # the formation drove through the gap
    assert lost[0] <= 0.02 * scans, lost
    assert np.median(errors) < 0.02 and np.max(errors) < 0.1, (np.median(errors), np.max(errors))
    res = sim.result()
    assert res.min_obstacle_clearance is not None and res.min_obstacle_clearance < 1.0  # and passed the walls


_FIRST_SCAN = """
import json, sys, time
import numpy as np
from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.core import AgentCore
from omniform.simulation.engine import run_batch
s = load_scenario("wall-gap")
a = AgentCore(s, AgentSettings(robot=0))
if sys.argv[1] == "warm":
    a.warm_up()
sim = BridgeSim(s)
sim.observe()
r = sim.scans.ranges[0]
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
    # controller.type dwa robot by robot (control/dwa/agent.py): own scan, odometry, the relayed
    # odometry and the graph neighbours' broadcast DWA velocities; the stepped engine's DWA in lidar
    # mode is the second method (same scenario, same lidar model, all robots in one process)
    # the safety filter off: this compares the agents' DWA with the engine's (with it on the agents'
    # formation RMSE is 0.026 m, the engine's stepped DWA lower; see docs/safety.md)
    over = ["sensing.mode=lidar", "controller.type=dwa", "controller.safety.enabled=false"]
    s = load_scenario("exp2-two-obstacles", over)
    engine = run_batch(s, engine="stepper").results[0]
    sim, agents = _loop(s)
    r = sim.result()
    assert engine.success and r.success, r
    assert r.extras["collided_robots"] == [] and r.min_obstacle_clearance is not None
    assert r.min_obstacle_clearance > 0.1
    assert r.formation_rmse < 0.02 and r.final_formation_error <= s.success.formation_tolerance
    # DWA drives at its own speed, not the reference's: both reach the goal 8 m away in 20-35 s
    # (23.6 s and 24.0 s with the DWA changes for waypoint goals, docs/controller.md; 32 s before)
    assert r.time_to_goal is not None and engine.time_to_goal is not None
    assert 20.0 < r.time_to_goal < 35.0 and 20.0 < engine.time_to_goal < 35.0
    st = agents[0].status(sim.t)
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
    # the safety filter off: the law's formation error under the two loop rates (with it on the
    # agents' RMSE is 0.028 m against the engine's 0.006 m; see docs/safety.md, "not yet explained")
    s = load_scenario("exp2-two-obstacles", ["sensing.mode=lidar", "controller.safety.enabled=false"])
    engine = run_batch(s).results[0]
    sim, agents = _loop(s)
    held, held_agents = _loop(s, settings={"control_rate": 0})
    r, r_held = sim.result(), held.result()
    assert r.success and r_held.success
    # bound for 50 Hz with 20 ms of link latency allowed, d_i = 2
    assert agents[0].agent.c_f == pytest.approx(1 / (2 * (0.02 + 0.02) * 2))
    assert held_agents[0].agent.c_f == pytest.approx(5.5 / 4)  # bound for 5.5 Hz
    assert r.formation_rmse <= 1.25 * engine.formation_rmse + 1e-3
    assert r.formation_rmse < r_held.formation_rmse / 3
    assert r.time_to_goal is not None and engine.time_to_goal is not None
    assert abs(r.time_to_goal - engine.time_to_goal) < 1.0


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
    others = a[0].relay.others_at(1.1)
    np.testing.assert_allclose(others[2], [3.0 + 0.3 * 0.1, 30.0])
    # a stale row does not replace a newer one; rows about oneself, NaN rows and unknown robots are ignored
    a[0].on_motion(np.array([[3, 0.5, 9.0, 9.0, 0.0, 0.0, 0.0], [0, 2.0, 5.0, 5.0, 0, 0, 0],
                             [1, np.nan, 0, 0, 0, 0, 0], [9, 2.0, 0, 0, 0, 0, 0]]))
    np.testing.assert_allclose(a[0].relay.heard[3, :3], [1.0, 3.0, 30.0])
    assert np.isnan(a[0].relay.heard[0]).all()
    np.testing.assert_allclose(a[0].relay.heard[1, :3], [1.0, 1.0, 10.0])
    assert a[0].ignored["motion_rows"] == 2  # the NaN row and robot 9 (its own row is no fault)
    with pytest.raises(ValueError, match=r"motion rows must be \(R, 7\)"):
        a[0].relay.on_motion(np.zeros((2, 3)))
    a[0].on_motion(np.zeros((2, 3)))  # the agent ignores a malformed message and counts it
    assert a[0].ignored["motion_rows"] == 3
    # too old to use: after motion_timeout a relayed pose moves nothing
    assert np.isnan(a[0].relay.others_at(1.0 + 0.6)).all()


def test_bad_agent_settings_are_refused() -> None:
    s = load_scenario("wall-gap")
    with pytest.raises(ValueError, match="control_rate must be a non-negative finite number"):
        AgentCore(s, AgentSettings(robot=0, control_rate=-1.0))
    with pytest.raises(ValueError, match="motion_timeout must be a positive finite number"):
        AgentCore(s, AgentSettings(robot=0, motion_timeout=float("nan")))
