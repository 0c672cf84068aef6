"""One closest point per surface facing the robot (perception.obstacles.obstacle_points): a scan
cluster made of two obstacles that touch, or of a corner seen from inside, faces the robot with two
surfaces, and each gives its own point, as ideal sensing gives one per obstacle; a convex outline
gives one. Geometry by hand: the feet of the perpendiculars from the robot at the origin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.perception.reference import cluster_scan, validate_scan_stats

from omniform.perception import LidarConfig, ScanPerception
from omniform.perception.obstacles import obstacle_points
from omniform.perception.params import ObstacleParams, obstacle_param_vector
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

CFG = LidarConfig().noiseless()

#: the corner where a robot touched the disc (docs/perception.md), moved so that the robot is at
#: the origin: a wall 0.34 m above it and a disc of radius 1.6 that meets the wall at x = 0.98
WALL_AND_DISC = [
    {"segment": {"from": [-4.46, 0.34], "to": [1.54, 0.34]}},
    {"circle": {"center": [1.54, -1.16], "radius": 1.6}},
]
DISC_FOOT = np.array([1.54, -1.16]) * (1.0 - 1.6 / math.hypot(1.54, 1.16))


def _closest(world: World, cfg: LidarConfig = CFG, seed: int | None = None) -> ScanPerception:
    seeds = None if seed is None else np.array([seed], dtype=np.uint64)
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=cfg, seeds=seeds)[0, 0]
    return ScanPerception([], np.zeros((0, 2)), cfg).update(r)


def _near(points: np.ndarray, target: np.ndarray, atol: float) -> bool:
    return bool(np.any(np.linalg.norm(points - target, axis=1) <= atol))


def test_a_wall_and_a_disc_that_touch_give_both_closest_points() -> None:
    res = _closest(World.from_obstacles(WALL_AND_DISC))
    # nearest first: the disc (0.328 m), then the wall's foot (0.34 m); farther, the wall's far end
    # and the disc's flank come as clusters of their own (sparse returns at a grazing angle)
    assert res.edge is not None
    near = np.hypot(res.closest[:, 0], res.closest[:, 1]) < 0.5
    assert near.sum() == 2
    np.testing.assert_allclose(res.closest[0], DISC_FOOT, atol=0.02)
    np.testing.assert_allclose(res.closest[1], [0.0, 0.34], atol=0.01)
    assert not res.edge[near].any()


def test_the_batch_perception_gives_the_same_rows() -> None:
    from omniform.perception import FastPerception

    world = World.from_obstacles(WALL_AND_DISC)
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=CFG)
    fp = FastPerception(1, [[]], np.zeros((1, 2)), CFG)
    _, _, away, count = fp.update(r)
    single = _closest(world)
    assert count[0, 0] == single.closest.shape[0] >= 2
    np.testing.assert_allclose(-away[0, 0, : count[0, 0]], single.closest, atol=1e-12)


def test_a_room_corner_seen_from_inside_gives_both_walls() -> None:
    # walls x = 0.8 and y = 1 meeting at (0.8, 1): feet (0.8, 0) and (0, 1), the corner 1.28 m away
    world = World.from_obstacles([
        {"segment": {"from": [0.8, -3.0], "to": [0.8, 1.0]}},
        {"segment": {"from": [0.8, 1.0], "to": [-3.0, 1.0]}},
    ])
    res = _closest(world)
    assert res.closest.shape == (2, 2)
    np.testing.assert_allclose(res.closest[0], [0.8, 0.0], atol=0.01)
    np.testing.assert_allclose(res.closest[1], [0.0, 1.0], atol=0.01)


@pytest.mark.parametrize(
    ("obstacle", "foot"),
    [
        # a box seen across its corner: both faces end at the corner (1, 1), one point
        ({"polygon": [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]}, [1.0, 1.0]),
        # a box seen across one face: its foot (1.5, 0)
        ({"polygon": [[1.5, -0.5], [2.5, -0.5], [2.5, 0.5], [1.5, 0.5]]}, [1.5, 0.0]),
        # a disc wider than a circle fit takes (max_circle_radius 2 m): a polyline, one point
        ({"circle": {"center": [0.0, 4.0], "radius": 3.0}}, [0.0, 1.0]),
    ],
)
def test_a_convex_outline_gives_one_point_per_cluster_with_range_noise(obstacle: dict, foot: list) -> None:
    world = World.from_obstacles([obstacle])
    op = obstacle_param_vector(ObstacleParams())
    noisy = LidarConfig()  # the RPLidar's range noise and dropouts
    for cfg, seed in [(CFG, None), *((noisy, s) for s in range(20))]:
        seeds = None if seed is None else np.array([seed], dtype=np.uint64)
        r = scan_world(world, np.zeros((1, 1, 2)), cfg=cfg, seeds=seeds)[0, 0]
        r, _ = validate_scan_stats(r, cfg.beams, cfg.min_range, cfg.max_range)
        # returns sparse at a grazing angle, noise and dropouts can split the outline into
        # clusters, each with its own point; within one cluster a convex outline has one
        for c in cluster_scan(r, cfg):
            out = np.zeros((len(c.points), 2))
            n = obstacle_points(np.ascontiguousarray(c.points), np.ascontiguousarray(c.ranges), op, out)
            assert n == 1, f"seed {seed}: {out[:n]}"
        # the nearest point is as far as the foot (a polyline's foot, or a dropout-split cluster's
        # nearest point, may lie a little along the surface)
        q = _closest(world, cfg, seed).closest[0]
        assert abs(np.hypot(*q) - np.hypot(*foot)) < 0.03, f"seed {seed}: {q}"


def test_the_points_of_a_hand_made_corner() -> None:
    # returns on y = 0.5 (x from 1 down to −1) then on x = −1 (y from 0.5 down to −1): two surfaces
    # with feet (0, 0.5) and (−1, 0); the corner (−1, 0.5) is 1.12 m away; spacing 1 cm
    top = np.stack([np.linspace(1.0, -1.0, 201), np.full(201, 0.5)], axis=1)
    side = np.stack([np.full(150, -1.0), np.linspace(0.49, -1.0, 150)], axis=1)
    pts = np.ascontiguousarray(np.concatenate([top, side]))
    out = np.zeros((pts.shape[0], 2))
    op = obstacle_param_vector(ObstacleParams())
    n = obstacle_points(pts, np.hypot(pts[:, 0], pts[:, 1]), op, out)
    assert n == 2
    np.testing.assert_allclose(out[0], [0.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(out[1], [-1.0, 0.0], atol=1e-9)
    # the same corner seen from outside, beyond it: the faces end at the corner, one point
    far = pts + np.array([2.0, -2.0])
    assert obstacle_points(far, np.hypot(far[:, 0], far[:, 1]), op, out) == 1
