"""The ROS 2 deployment end to end: 4 agent processes + the bridge over DDS on localhost.

Each test runs ``omniform ros launch`` as a user would, in its own ROS_DOMAIN_ID so parallel runs do
not cross-talk, and checks what the run summary and the recorded bag say against independent counts
(scan rate × simulated time) and the ground truth scored by the bridge.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from omniform.deploy.ros2.recorder import bag_counts


def _domain(k: int) -> int:
    return 20 + (os.getpid() * 3 + k) % 80


def _launch(*args: str, timeout: float = 300) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "omniform.cli.main", "ros", "launch", *args, "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def wall_gap_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """One recorded lockstep run of wall-gap (summary, bag), shared by the tests that read it."""
    bag = tmp_path_factory.mktemp("wall_gap") / "run_bag"
    return _launch("wall-gap", "--domain-id", str(_domain(0)), "--bag", str(bag)), bag


def test_four_agents_reach_the_goal_and_the_bag_holds_every_topic(
    wall_gap_run: tuple[dict[str, Any], Path],
) -> None:
    d, bag = wall_gap_run
    r = d["results"][0]
    assert r["success"], d
    assert r["collided_robots"] == []
    assert r["min_robot_separation"] > 2 * 0.15
    assert r["final_formation_error"] <= 0.1
    codes = {e["code"] for e in d["ros"]["events"]}
    assert not codes & {"scan_stale", "odom_stale", "neighbour_lost", "neighbour_halted"}, d["ros"]["events"]
    assert all(code == 0 for code in d["exit_codes"].values()), d["exit_codes"]
    # the gains the agents reported: c_f bounded for the 50 Hz loop + 20 ms latency, d_i = 2
    assert d["gains"]["c_f"] == [6.25] * 4 and d["gains"]["loop_period_s"] == [0.04] * 4, d["gains"]

    # the latency figure: every scan answered, milliseconds from scan publication to cmd_vel arrival
    lat = d["ros"]["scan_to_cmd_ms"]
    sim_t = d["ros"]["sim_time_s"]
    n_scans = math.floor(sim_t * 5.5 + 1e-9) + 1  # scans at t = 0, 1/5.5, ... up to the end
    assert lat["samples"] >= 4 * (n_scans - 1)
    assert 0 < lat["median"] < 1000
    for a in d["agents"]:
        assert a["latency_ms"]["samples"] == a["cpu_ms"]["samples"] == a["counts"]["scans"]
        # the compiled perception, loaded before the first scan: no compilation inside the scan loop
        # (compiling takes seconds; the watchdog's 0.6 s scan timeout never fired, checked above).
        # What a scan costs is a speed figure: benchmarks/bench_ros_latency.py against its 5 ms target
        assert a["first_scan_ms"] < 1500, a

    counts = bag_counts(bag)
    pub = d["ros"]["messages_published"]
    for i in range(4):
        ns = f"/robot{i}"
        assert counts[f"{ns}/scan"] == ("sensor_msgs/msg/LaserScan", pub[f"{ns}/scan"])
        assert abs(pub[f"{ns}/scan"] - n_scans) <= 1
        assert counts[f"{ns}/odom"] == ("nav_msgs/msg/Odometry", pub[f"{ns}/odom"])
        assert abs(pub[f"{ns}/odom"] - (round(sim_t * 50) + 1)) <= 2  # 50 Hz and the final sample
        kind, n_cmd = counts[f"{ns}/cmd_vel"]
        assert kind == "geometry_msgs/msg/Twist"
        agent = d["agents"][i]["counts"]
        # one per scan and per between-scan tick, plus the watchdog's and the exit's braking and zeros
        assert n_cmd == agent["commands"] + agent["tick_commands"] + agent["zero_commands"]
        # commands between scans at 50 Hz: about 8 per scan period while driving
        assert agent["tick_commands"] > 5 * agent["scans"], agent
        assert counts[f"{ns}/zeta"][1] == agent["zeta_sent"] == agent["scans"] + agent["tick_commands"]
        assert counts[f"{ns}/motion"] == ("std_msgs/msg/Float64MultiArray", agent["motion_sent"])
        assert counts[f"{ns}/status"][1] >= 1
    assert counts["/clock"][1] == pub["/clock"]
    assert counts["/markers"] == ("visualization_msgs/msg/MarkerArray", pub["/markers"])
    assert counts["/sim/status"][1] >= 1
    assert counts["/tf"] == ("tf2_msgs/msg/TFMessage", pub["/tf"])
    assert pub["/tf"] == pub["/robot0/odom"]  # one TFMessage (all robots) per odometry tick
    assert counts["/tf_static"] == ("tf2_msgs/msg/TFMessage", 1)
    # the messages deserialize with the bag's own definitions (what ros2 bag / Foxglove read)
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        conn = next(c for c in reader.connections if c.topic == "/robot0/scan")
        _, _, raw = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(raw, conn.msgtype)
    assert len(msg.ranges) == 360 and msg.header.frame_id == "robot0/laser"


def test_killed_agent_the_survivors_stop_hold_and_reach_the_goal() -> None:
    # wall-gap's cycle 0-1, 0-2, 1-3, 2-3 without robot 0 is the path 1-3-2 (connected: no edge added)
    d = _launch("wall-gap", "--domain-id", str(_domain(1)), "--kill", "0@3.0")
    assert d["killed"] == [0]
    # the launcher kills when it sees the clock pass 3 s; in lockstep the simulation runs faster than
    # real time, so a busy machine can delay that in sim time: the detection is timed from the kill
    t_kill = d["killed_at"]["0"]
    assert 3.0 <= t_kill < 5.0
    r = d["results"][0]
    # the survivors reach the goal in the reduced formation, scored as the simulators score them
    assert r["success"], d
    assert r["collided_robots"] == [] and r["final_formation_error"] <= 0.1
    assert r["robots_failed"] == [0] and r["robots_declared_dead"] == 1
    team = d["ros"]["team"]
    assert team["failures"] == [{"robot": 0, "at": 3.0}]
    (dec,) = team["declared_dead"]
    # robot 0's neighbours (1, 2) declare it 1 s (neighbour_timeout) after its last message
    assert dec["robot"] == 0 and dec["by"] in (1, 2) and t_kill + 0.9 < dec["t"] < t_kill + 1.0 + 0.5
    assert set(team["rewired_at"]) == {"1", "2", "3"}
    # each agent rewires when it learns of the death, stamped with its own clock (its latest
    # odometry, 50 Hz): a teammate that handles the declarer's broadcast before its own odometry of
    # that tick rewires one tick "before" the declaration (seen: 4.00 against 4.02), never more
    assert r["rewired_at"] == min(team["rewired_at"].values())
    assert abs(r["rewired_at"] - dec["t"]) <= 0.02 + 1e-9
    # the team stands still during the hold (comms.rewire_hold = 1 s), then moves on
    assert dec["t"] < team["stopped_at"] < dec["t"] + 1.0 < team["moving_again_at"] < dec["t"] + 2.0
    codes = {(e["robot"], e["code"]) for e in d["ros"]["events"]}
    assert {(1, "rewiring"), (2, "rewiring"), (3, "rewiring")} <= codes
    assert not {c for _, c in codes} & {"neighbour_lost", "declared_dead"}, d["ros"]["events"]
    assert d["ros"]["final_speed"][0] == 0.0  # the dead robot's body stays where it braked
    # the survivors ended cleanly (SIGINT → last zero command, exit 0), no crash
    assert [d["exit_codes"][f"agent{i}"] for i in (1, 2, 3)] == [0, 0, 0]
    assert d["exit_codes"]["bridge"] == 0


def test_bridge_comms_failure_the_team_rewires_and_reaches_the_goal() -> None:
    # the path 0-1-3-2 loses robot 1 at 3 s: robot 0 would be cut off, the rule adds the edge 0-3;
    # robot 1's agent falls silent by itself, the bridge brakes its body and stops waiting for it
    d = _launch(
        "wall-gap", "--domain-id", str(_domain(4)), "--set", "formation.edges=[[0,1],[1,3],[3,2]]",
        "--set", "comms.failures=[{robot: 1, at: 3.0}]",
    )  # fmt: skip
    r = d["results"][0]
    assert r["success"], d
    assert r["collided_robots"] == [] and r["final_formation_error"] <= 0.1
    assert r["robots_failed"] == [1] and r["robots_declared_dead"] == 1
    team = d["ros"]["team"]
    (dec,) = team["declared_dead"]
    assert dec["robot"] == 1 and dec["by"] in (0, 3) and 3.9 < dec["t"] < 4.5
    assert dec["t"] + 1.0 < team["moving_again_at"] < dec["t"] + 2.0
    assert d["ros"]["lockstep_missed"][1] == 0  # the bridge stopped waiting for the dead robot at once
    a1 = d["agents"][1]["counts"]
    assert a1["scans"] <= math.floor(3.0 * 5.5) + 1  # it answered no scan from 3 s on
    assert d["ros"]["final_speed"][1] == 0.0
    assert all(code == 0 for code in d["exit_codes"].values()), d["exit_codes"]


def test_bridge_paced_at_the_wall_clock_with_four_robots() -> None:
    """--rate 1 paces the simulation against the wall clock. Whether the machine keeps up is a
    speed figure (benchmarks/bench_ros_latency.py prints the lag and the real-time factor); what a
    user relies on is that the bridge never runs ahead of the clock and reports every tick."""
    d = _launch("wall-gap", "--domain-id", str(_domain(2)), "--rate", "1", "--set", "sim.t_max=3")
    ros = d["ros"]
    lag = ros["odom_lag_ms"]
    assert ros["sim_time_s"] == pytest.approx(3.0, abs=0.05)
    # odometry at 50 Hz over 3 s, each tick timed against its wall-clock slot
    assert lag["ticks"] == 150
    assert lag["median"] <= lag["p99"] <= lag["max"] and lag["late_ticks"] <= lag["ticks"]
    # paced, never ahead: 3 s of simulation take at least 3 s of wall time (factor ≤ 1)
    assert 0.0 < ros["real_time_factor"] <= 1.02
    assert lag["median"] > -1.0  # a tick is never published before its slot


def test_dwa_agents_over_dds_drive_the_formation() -> None:
    # controller.type dwa, one process per robot: the DWA velocities travel on dwa_velocity between
    # graph neighbours, the teammates' odometry on motion. The first 6 s:
    # reaching the goal on the agents' own observations is tests/deploy/test_agent_core.py's, in
    # process; here the same agents talk over DDS
    # Without the safety filter: with it the agents' formation RMSE on exp2 is 4× the engines' (a gap
    # not yet explained, docs/safety.md; tests/deploy/test_agent_core.py compares them without it)
    d = _launch("exp2-two-obstacles", "--domain-id", str(_domain(3)), "--set", "controller.type=dwa",
                "--set", "sensing.mode=lidar", "--set", "sim.t_max=6",
                "--set", "controller.safety.enabled=false")
    r = d["results"][0]
    assert r["failure"] == "timeout", d  # still on its way at 6 s, nothing else went wrong
    assert r["collided_robots"] == [] and r["min_obstacle_clearance"] > 0.1
    # the formation holds over DDS: well inside the 0.1 m success tolerance (measured 0.0375 m over
    # these first 6 s on a fresh checkout; the whole run's RMSE is lower, the start is its worst part)
    assert r["formation_rmse"] < 0.05
    codes = {e["code"] for e in d["ros"]["events"]}
    bad = {"scan_stale", "odom_stale", "neighbour_lost", "neighbour_halted", "unreachable"}
    assert not codes & bad, codes
    assert all(a["counts"]["tick_commands"] > 0 for a in d["agents"])
    assert d["ros"]["messages_published"].get("/robot0/scan", 0) >= 6 * 5.5


def test_bad_launch_arguments_are_clear_errors() -> None:
    base = [sys.executable, "-m", "omniform.cli.main", "ros", "launch"]
    out = subprocess.run([*base, "wall-gap", "--kill", "two@3"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--kill expects ROBOT@SECONDS" in out.stderr
    out = subprocess.run([*base, "wall-gap", "--kill", "9@3"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "cannot kill robot 9" in out.stderr
    out = subprocess.run([*base, "no-such-scenario"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr


def test_bridge_tf_equals_the_odometry(wall_gap_run: tuple[dict[str, Any], Path]) -> None:
    """/tf and /tf_static, read back from the bag with rosbags' Kilted definitions: the tree
    world → robot<i>/odom → robot<i>/base_link → robot<i>/laser, and the moving transform is the
    odometry pose of the same stamp."""
    from rosbags.highlevel import AnyReader

    _, bag = wall_gap_run
    tf: dict[tuple[str, int], Any] = {}
    odom: dict[tuple[str, int], Any] = {}
    with AnyReader([bag]) as reader:
        topics = [c for c in reader.connections if c.topic.startswith("/tf") or c.topic.endswith("/odom")]
        static = []
        for conn, _, raw in reader.messages(connections=topics):
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/tf_static":
                static.extend(m.transforms)
            elif conn.topic == "/tf":
                for tr in m.transforms:
                    tf[(tr.child_frame_id, tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec)] = tr
            else:
                key = (m.child_frame_id, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
                odom[key] = m
    robots = [f"robot{i}" for i in range(4)]
    assert sorted((t.header.frame_id, t.child_frame_id) for t in static) == sorted(
        [("world", f"{r}/odom") for r in robots] + [(f"{r}/base_link", f"{r}/laser") for r in robots]
    )
    for t in static:  # the odometry is ground truth in world; wall-gap's lidar sits at the body centre
        v, q = t.transform.translation, t.transform.rotation
        assert (v.x, v.y, v.z, q.x, q.y, q.z, q.w) == (0, 0, 0, 0, 0, 0, 1)
    assert len(odom) > 4 * 100 and set(tf) == set(odom)
    for key, o in odom.items():
        tr = tf[key]
        assert o.header.frame_id == "world"
        assert tr.header.frame_id == f"{key[0].split('/')[0]}/odom"
        v, q = tr.transform.translation, tr.transform.rotation
        p, oq = o.pose.pose.position, o.pose.pose.orientation
        assert (v.x, v.y, v.z) == (p.x, p.y, p.z)
        assert (q.x, q.y, q.z, q.w) == (oq.x, oq.y, oq.z, oq.w)
    # the robots moved: the transforms are not a constant
    assert len({round(t.transform.translation.x, 3) for t in tf.values()}) > 10
