"""The bridge's ROS-free simulation on the episode stepper: actuation, command timeout, frames,
the scenario's lidar, the engines' scorer and plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import scenario_from_dict
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.simulation.sensors.lidar_sensing import LidarSensing


def _scenario(**kw: object) -> object:
    d = {
        "name": "t",
        "robots": {"start": [[0.0, 0.0], [5.0, 0.0]], "radius": 0.2},
        "formation": {"positions": [[0.0, 0.0], [5.0, 0.0]]},
        "goal": {"position": [20.0, 0.0]},
        "sim": {"dt": 0.01, "t_max": 30.0},
    }
    d.update(kw)
    return scenario_from_dict(d)


def test_commanded_robot_follows_the_actuator_profile() -> None:
    sim = BridgeSim(_scenario())
    sim.warm_up()  # on a copy: this episode stays at its start
    assert sim.t == 0.0 and sim.position[0, 0] == 0.0
    for _ in range(100):
        sim.set_command(0, 0.5, 0.0, 0.0)
        sim.step()
    # v_k = min(0.01 k, 0.5) under the 1 m/s² limit, p += v_k dt: 0.01² Σ_{k≤50} k + 50 · 0.5 · 0.01
    expected = 0.0001 * sum(range(1, 51)) + 50 * 0.5 * 0.01
    assert sim.position[0, 0] == pytest.approx(expected, abs=1e-9)
    assert sim.position[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert sim.result().path_length[0] == pytest.approx(expected, abs=1e-9)
    assert sim.position[1, 0] == 5.0  # never commanded


def test_stale_command_brakes_to_zero() -> None:
    sim = BridgeSim(_scenario(), cmd_timeout=0.5)
    sim.set_command(0, 0.5, 0.0, 0.0)
    for _ in range(200):  # 2 s with the command sent once at t = 0
        sim.step()
    assert sim.velocity[0, 0] == pytest.approx(0.0, abs=1e-12)
    # moving while fresh (0.5 s: 0.5 m/s reached at 0.5 s), then braking at 1 m/s² for 0.5 s
    assert 0.2 < sim.position[0, 0] < 0.5


def test_body_frame_command_is_rotated_by_the_heading() -> None:
    sim = BridgeSim(_scenario())
    for _ in range(100):  # a quarter turn on the spot: ω = π/2 rad/s for 1 s
        sim.set_command(0, 0.0, 0.0, math.pi / 2)
        sim.step()
    assert sim.yaw[0] == pytest.approx(math.pi / 2, abs=1e-9)
    assert sim.odometry()[3][0] == pytest.approx(math.pi / 2)  # the yaw rate the odometry reports
    np.testing.assert_allclose(sim.position[0], [0.0, 0.0], atol=1e-12)
    for _ in range(100):
        sim.set_command(0, 0.3, 0.0, 0.0)  # forward in the body frame: +y in the world
        sim.step()
    assert sim.position[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert sim.position[0, 1] > 0.2


def test_robots_driven_into_each_other_collide() -> None:
    sim = BridgeSim(_scenario())
    while not sim.done:
        sim.set_command(0, 0.7, 0.0, 0.0)
        sim.set_command(1, -0.7, 0.0, 0.0)
        sim.step()
    res = sim.result()
    assert res.failure == "collision"
    assert res.extras["collided_robots"] == [0, 1]
    assert res.min_robot_separation < 0.4
    # 4.6 m of gap closed by two robots at ≤ 0.7 m/s (0.35 s to accelerate): at least 3.3 s
    assert sim.t > 3.3


def test_obstacle_hit_and_scan_sees_it() -> None:
    s = _scenario(world={"obstacles": [{"circle": {"center": [2.0, 0.0], "radius": 0.5}}]})
    sim = BridgeSim(s)
    assert sim.observe()  # the first scan, at t = 0
    # beam 180 looks along +x: the circle's near side is 1.5 m away (1 % noise, 1 % dropouts)
    ahead = sim.scans.ranges[0, 178:183]
    assert np.nanmin(np.where(np.isfinite(ahead), ahead, np.nan)) == pytest.approx(1.5, rel=0.05)
    while not sim.done:
        sim.set_command(0, 0.5, 0.0, 0.0)
        sim.step()
    res = sim.result()
    assert res.failure == "collision" and res.extras["collided_robots"] == [0]
    assert sim.position[0, 0] == pytest.approx(2.0 - 0.5 - 0.2, abs=0.01)


def test_a_cut_corner_is_a_waypoint_failure_with_its_deviation() -> None:
    # both robots drive the diagonal from (0, 0) to (1, 1) (the centroid too) while the goal path is
    # (0, 0) → (1, 0) → (1, 1): a point (x, x) is min(x, 1 − x) from that polyline, 0.5 m at most,
    # and it never comes nearer than √2/2 m to the corner (1, 0), outside the 0.25 m waypoint radius
    s = _scenario(
        robots={"start": [[-0.5, 0.0], [0.5, 0.0]], "radius": 0.2},
        formation={"positions": [[-0.5, 0.0], [0.5, 0.0]]},
        goal={"waypoints": [[1.0, 0.0], [1.0, 1.0]], "tolerance": 0.1},
        sim={"dt": 0.01, "t_max": 20.0},
    )
    sim = BridgeSim(s)
    while not sim.done:
        c = sim.position.mean(axis=0)
        v = 0.2 * (np.array([1.0, 1.0]) - c) / max(np.hypot(*(np.array([1.0, 1.0]) - c)), 0.2)
        for i in range(2):
            sim.set_command(i, v[0], v[1], 0.0)
        sim.step()
    r = sim.result()
    assert r.failure == "waypoint" and not r.success
    assert r.waypoints_missed == 1
    assert r.max_path_deviation == pytest.approx(0.5, abs=0.01)
    np.testing.assert_allclose(r.failure_position, [1.0, 1.0], atol=0.1)
    # a point goal has neither
    r0 = BridgeSim(_scenario()).result()
    assert r0.max_path_deviation is None and r0.waypoints_missed is None


def test_scans_follow_the_scenario_lidar() -> None:
    # a 90-beam half-circle lidar at 10 Hz, mounted 0.1 m ahead of the body centre, without noise:
    # beam 45 looks along +x from x = 0.1 and reads the circle's near side exactly
    lidar = {"beams": 90, "fov": math.pi, "rate_hz": 10.0, "noise_sd_rel": 0.0, "dropout": 0.0,
             "mount_offset": [0.1, 0.0]}  # fmt: skip
    s = _scenario(
        world={"obstacles": [{"circle": {"center": [2.0, 0.0], "radius": 0.5}}]}, sensing={"lidar": lidar}
    )
    sim = BridgeSim(s)
    assert (sim.lidar.beams, sim.lidar.fov, sim.lidar.mount_offset) == (90, math.pi, (0.1, 0.0))
    scans = sum(sim.step() for _ in range(100))  # 1 s at sim.dt = 0.01
    assert scans == 10
    assert sim.scans.ranges.shape == (2, 90)
    assert sim.scans.ranges[0, 45] == pytest.approx(1.4, abs=1e-9)
    assert np.isinf(sim.scans.ranges[0, :20]).all()  # the rear half is outside the field of view


def test_scans_are_the_engines_lidar_sensing_scans() -> None:
    # same ranges, noise and dropouts as the stepped engine's lidar part on the same episode
    s = _scenario(world={"obstacles": [{"circle": {"center": [2.0, 1.0], "radius": 0.5}}]})
    sim = BridgeSim(s)
    engine = LidarSensing(sim.setup)
    scans = []
    for _ in range(60):  # scans at t = 0, 0.19, 0.37, 0.55 (5.5 Hz on the 0.01 s steps)
        engine.observe(sim.stepper.truth())
        if sim.step():
            np.testing.assert_array_equal(sim.scans.ranges, engine.ranges[0])
            scans.append(sim.scans.ranges.copy())
    assert len(scans) == 4
    # the robots stand still: the scans differ only by their noise, which advances with each scan
    assert not np.array_equal(scans[0], scans[1])


def test_mujoco_backend_drives_the_bodies_and_casts_in_the_physics_world() -> None:
    s = _scenario(backend="mujoco", world={"obstacles": [{"circle": {"center": [2.0, 0.0], "radius": 0.5}}]})
    sim = BridgeSim(s)
    assert sim.observe()
    assert sim.scans.ranges[0, 180] == pytest.approx(1.5, rel=0.05)
    for _ in range(100):
        sim.set_command(0, 0.5, 0.0, 0.0)
        sim.act()
    assert 0.2 < sim.position[0, 0] < 0.5  # about the actuator profile's 0.375 m, in rigid bodies
    assert abs(sim.position[1, 0] - 5.0) < 0.01
    assert sim.result().extras["backend"] == "mujoco"
