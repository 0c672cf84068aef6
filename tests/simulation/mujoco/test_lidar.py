"""The ray-cast lidar against the 2D engine's analytic lidar (simulation/sensors/lidar.py), same world."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from omniform.config import builtin_names, load_scenario
from omniform.perception.lidar import LidarConfig
from omniform.simulation.mujoco.lidar import RayLidar
from omniform.simulation.mujoco.model import build_scene
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

from .conftest import mujoco_scenario


def _posed(s, yaw, t=0.0):
    """Model and data with the robots at their starts, headings ``yaw``, moving obstacles at time t."""
    sc = build_scene(s)
    d = mujoco.MjData(sc.model)
    mujoco.mj_resetDataKeyframe(sc.model, d, 0)
    world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
    if world.n_obstacles:
        off = world.offsets(np.array([t]))[0]
        for k in np.flatnonzero(sc.mocap >= 0):
            d.mocap_pos[sc.mocap[k], :2] = sc.references[k, :2] + off[k]
    for i in range(s.n_robots):
        d.qpos[sc.qpos[i, 2]] = yaw[i]
    mujoco.mj_kinematics(sc.model, d)
    return sc, d, world


def _compare(s, yaw, cfg, t=0.0, seeds=(0,), step=0):
    sc, d, world = _posed(s, yaw, t)
    mj = RayLidar(sc, cfg).scan([d], np.asarray(seeds), step)
    ref = scan_world(world, np.asarray(s.robots.start, dtype=float)[None], yaw[None], time=t, cfg=cfg,
                     seeds=np.asarray(seeds), step=step)
    return mj, ref


@pytest.mark.parametrize("name", builtin_names())
def test_noise_free_scan_matches_the_2d_scan_within_1cm_per_beam(name):
    s = load_scenario(name, ["backend=mujoco"])
    yaw = np.random.default_rng(7).uniform(-np.pi, np.pi, s.n_robots)
    cfg = LidarConfig().noiseless()
    mj, ref = _compare(s, yaw, cfg)
    assert np.array_equal(np.isfinite(mj), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert hit.sum() > 0
    assert np.max(np.abs(mj[hit] - ref[hit])) < 0.01


def test_every_shape_kind_and_a_moving_obstacle_match():
    s = mujoco_scenario(
        robots={"start": [[0, 0], [1, 0.5], [-1, 1]]},
        formation={"positions": [[0, 0], [1, 0.5], [-1, 1]]},
        world={"obstacles": [
            {"circle": {"center": [3, 1], "radius": 0.5}},
            {"polygon": [[-3, -1], [-2, -1.5], [-1.5, -0.5], [-2.5, 0.2]]},
            {"segment": {"from": [-4, 3], "to": [4, 3.5]}},
            {"circle": {"center": [0, -3], "radius": 0.3}, "motion": {"velocity": [0.4, 0.1]}},
            {"polygon": [[4, -3], [5, -3], [5, -2]], "motion": {"waypoints": [[2, -2]], "speed": 0.5}},
        ]},
    )
    yaw = np.array([0.3, -1.0, 2.0])
    cfg = LidarConfig(beams=720, mount_offset=(0.05, 0.02), mount_yaw=0.2).noiseless()
    mj, ref = _compare(s, yaw, cfg, t=3.0)
    assert np.array_equal(np.isfinite(mj), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert hit.sum() > 500  # walls, prisms, cylinders and the other robots' shrouds are all seen
    assert np.max(np.abs(mj[hit] - ref[hit])) < 0.01


def test_noise_and_dropouts_are_the_2d_engines_draw_for_draw():
    s = load_scenario("wall-gap", ["backend=mujoco"])
    yaw = np.zeros(s.n_robots)
    cfg = LidarConfig(noise_sd_rel=0.01, dropout=0.05)
    mj, ref = _compare(s, yaw, cfg, seeds=(12345,), step=17)
    free_mj, _ = _compare(s, yaw, cfg.noiseless())
    # the same beams drop out, and the noise is the same relative draw on (almost) the same range
    assert np.array_equal(np.isfinite(mj), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert np.max(np.abs(mj[hit] - ref[hit])) < 0.01 * 1.05
    both = hit & np.isfinite(free_mj)
    rel = (mj[both] - free_mj[both]) / free_mj[both]
    assert 0.007 < rel.std() < 0.013  # 1 % of range
    n_ret = np.isfinite(free_mj).sum()
    assert 0.02 < 1 - hit.sum() / n_ret < 0.09  # ≈ 5 % dropouts


def test_a_robot_never_sees_its_own_shroud_but_sees_the_others():
    s = mujoco_scenario(robots={"start": [[0, 0], [1, 0]]}, formation={"positions": [[0, 0], [1, 0]]})
    cfg = LidarConfig().noiseless()
    sc, d, _ = _posed(s, np.zeros(2))
    r = RayLidar(sc, cfg).scan([d], np.zeros(1), 0)[0]
    ahead = 180  # beam 180 looks along +x
    assert r[0, ahead] == pytest.approx(1.0 - cfg.shroud_radius, abs=1e-6)
    assert r[1, 0] == pytest.approx(1.0 - cfg.shroud_radius, abs=1e-6)
    # nothing else in this world: every other beam of robot 0 has no return
    assert np.isinf(np.delete(r[0], range(170, 191))).all()
