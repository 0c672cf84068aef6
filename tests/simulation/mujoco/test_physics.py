"""Rigid-body motion, contacts and odometry of the MuJoCo backend."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.simulation.mujoco.physics import MujocoPhysics

from .conftest import mujoco_scenario


def _run(s, v, seconds, starts=None, episodes=1, seeds=None):
    p0 = np.asarray(s.robots.start if starts is None else starts, dtype=float)
    ph = MujocoPhysics(s, np.repeat(p0[None], episodes, axis=0), seeds or list(range(episodes)))
    cmd = np.broadcast_to(np.asarray(v, dtype=float), ph.position.shape).copy()
    for _ in range(round(seconds / float(s.sim.dt))):
        ph.step(cmd)
    return ph


def test_commanded_half_metre_per_second_for_two_seconds_moves_one_metre(two_robots):
    ph = _run(two_robots, [[0.5, 0.0], [0.0, -0.5]], 2.0)
    moved = ph.position[0] - np.asarray(two_robots.robots.start)
    assert np.hypot(*moved[0]) == pytest.approx(1.0, abs=0.05)
    assert np.hypot(*moved[1]) == pytest.approx(1.0, abs=0.05)
    # straight: no sideways drift, no spin
    assert abs(moved[0, 1]) < 1e-6 and abs(moved[1, 0]) < 1e-6
    assert np.abs(ph.yaw).max() < 1e-6
    assert ph.velocity[0, 0, 0] == pytest.approx(0.5, abs=0.005)
    assert not ph.contact.any() and ph.collisions[0] is None


def test_the_force_limit_bounds_the_acceleration():
    # 20 kg and 40 N: at most 2 m/s², so 1 m/s takes 0.5 s; after 0.25 s the speed is ≤ 0.5 m/s
    s = mujoco_scenario(mujoco={"force_limit": 40.0, "wheel_damping": 0.0})
    ph = _run(s, [1.0, 0.0], 0.25)
    assert ph.velocity[0, 0, 0] == pytest.approx(0.5, abs=0.02)
    ph = _run(s, [1.0, 0.0], 1.0)
    assert ph.velocity[0, 0, 0] == pytest.approx(1.0, abs=0.01)


def test_driving_into_a_wall_is_a_collision_and_the_wall_stops_the_robot():
    s = mujoco_scenario(world={"obstacles": [{"segment": {"from": [1, -2], "to": [1, 2]}}]},
                        mujoco={"wall_thickness": 0.02})
    ph = _run(s, [[0.5, 0.0], [0.0, 0.0]], 4.0)
    # the chassis front (0.2125 m ahead of the centre) rests on the wall face at x = 0.99
    assert ph.position[0, 0, 0] == pytest.approx(0.99 - 0.2125, abs=0.01)
    c = ph.collisions[0]
    assert c is not None and c.robot == 0 and c.other == "obstacle 0"
    assert c.time == pytest.approx((0.99 - 0.2125) / 0.5, abs=0.1)
    assert c.position[0] == pytest.approx(0.99, abs=0.01)
    assert ph.contact[0]  # still pressing against it


def test_two_robots_that_meet_collide_with_each_other():
    s = mujoco_scenario(robots={"start": [[0, 0], [1.5, 0]]}, formation={"positions": [[0, 0], [1.5, 0]]})
    ph = _run(s, [[0.5, 0.0], [-0.5, 0.0]], 3.0)
    c = ph.collisions[0]
    assert c is not None and {c.robot, int(c.other.split()[1])} == {0, 1}
    # the 0.425 m long bodies stop about a body length apart
    assert ph.position[0, 1, 0] - ph.position[0, 0, 0] == pytest.approx(0.425, abs=0.02)


def test_a_moving_obstacle_follows_its_motion_and_pushes_a_robot():
    s = mujoco_scenario(world={"obstacles": [
        {"circle": {"center": [2, 0], "radius": 0.3}, "motion": {"velocity": [-0.5, 0.0]}}]})
    ph = _run(s, [0.0, 0.0], 4.0)
    m = ph.scene.mocap[0]
    assert ph.datas[0].mocap_pos[m, :2] == pytest.approx([0.0, 0.0], abs=1e-9)
    # it hit robot 0 after (2 − 0.3 − 0.2125) / 0.5 ≈ 3 s and has pushed it back since
    c = ph.collisions[0]
    assert c is not None and c.other == "obstacle 0"
    assert c.time == pytest.approx((2 - 0.3 - 0.2125) / 0.5, abs=0.05)
    assert ph.position[0, 0, 0] < -0.4


def test_odometry_is_exact_without_noise_and_drifts_like_a_random_walk_with_it(two_robots):
    ph = _run(two_robots, [0.5, 0.0], 1.0)
    assert np.array_equal(ph.odom_position, ph.position)
    s = mujoco_scenario(mujoco={"odometry": {"position_sd": 0.05}})
    ph = _run(s, [[0.5, 0.0], [0.0, 0.0]], 2.0, episodes=300)
    err = ph.odom_position[:, 0] - ph.position[:, 0]
    dist = ph.position[0, 0, 0] - 0.0
    # per axis SD = 0.05 · √distance; 300 samples give the SD within about ±8 %
    assert err.std(axis=0) == pytest.approx([0.05 * np.sqrt(dist)] * 2, rel=0.15)
    # a robot that does not move does not drift
    assert np.array_equal(ph.odom_position[:, 1], ph.position[:, 1])
