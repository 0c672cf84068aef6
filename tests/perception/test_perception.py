"""Perception from one scan, as a user notices it: neighbours found and kept, obstacles' closest
points, teammates never obstacles, clusters across the seam, bad scans, batch shapes."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.control.reactive.terms import avoidance_input
from omniform.perception import FastPerception, LidarConfig, NeighbourState, ScanError, ScanPerception
from omniform.perception.clustering import read_scan, scan_clusters
from omniform.perception.lidar import beam_angles
from omniform.perception.params import ClusterParams, cluster_param_vector
from omniform.perception.tracking import known_circle
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

CFG = LidarConfig()
QUIET = CFG.noiseless()
SQUARE = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])  # thesis Gazebo formation
WORLD = World.from_obstacles([
    {"circle": {"center": [-1.5, 2.5], "radius": 0.4}},
    {"circle": {"center": [3.0, 0.4], "radius": 0.5}},
    {"segment": {"from": [-4.0, -2.0], "to": [5.0, -2.0]}},
])


def others(i: int, n: int = 4) -> list[int]:
    return [j for j in range(n) if j != i]


def square_robot(i: int, cfg: LidarConfig) -> ScanPerception:
    """Robot i of the square formation, heading 0, predicting its neighbours at the desired offsets."""
    return ScanPerception(others(i), SQUARE[others(i)] - SQUARE[i], cfg)


def clusters(ranges: np.ndarray, cfg: LidarConfig) -> list[np.ndarray]:
    """The beam indices of every cluster of one scan, in scan order."""
    ang = beam_angles(cfg, body_frame=True)
    cp = cluster_param_vector(cfg, ClusterParams())
    _, _, _, order, start, nc = scan_clusters(read_scan(ranges, cfg.beams), np.cos(ang), np.sin(ang),
                                              0.0, 0.0, cp)
    return [order[start[k] : start[k + 1]] for k in range(nc)]


def neighbour_errors(cfg: LidarConfig, scans: int) -> np.ndarray:
    rng = np.random.default_rng(42)
    robots = [square_robot(i, cfg) for i in range(4)]
    errs = []
    for _ in range(scans):
        r = scan_world(WORLD, SQUARE[None], cfg=cfg, rng=rng)[0]
        for i in range(4):
            res = robots[i].update(r[i])
            assert res.valid.all()
            errs.append(res.rel - (SQUARE[others(i)] - SQUARE[i]))
    return np.array(errs)  # (scans·4, 3, 2)


def test_neighbours_exact_without_noise() -> None:
    err = np.hypot(*neighbour_errors(QUIET, 1).T)
    assert err.max() < 0.02


def test_neighbours_with_default_noise() -> None:
    e = neighbour_errors(CFG, 8)
    mean_err = np.hypot(*e.mean(axis=0).T)  # averaged over scans, per robot and neighbour
    assert mean_err.max() < 0.05
    assert np.hypot(*e.T).max() < 0.08  # every single scan is still close


def test_occluded_neighbour_is_lost_then_recovered() -> None:
    world = World.from_obstacles([])
    robot = ScanPerception([1, 2], np.array([[0.8, 0.0], [1.6, 0.0]]), QUIET)
    line = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.0]])
    states = []
    for _ in range(4):
        res = robot.update(scan_world(world, line[None], cfg=QUIET)[0, 0])
        states.append(int(res.states[1]))
        assert res.states[0] == NeighbourState.TRACKED
    # robot 2 was never visible behind robot 1: never valid, stale at its prior
    assert states == [NeighbourState.LOST] * 4 and not res.valid[1]
    np.testing.assert_allclose(res.rel[1], np.array([1.6, 0.0]))
    # now seen once: tracked; hide it again for lost_after scans → lost; visible → recovered
    visible = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.4]])
    res = robot.update(scan_world(world, visible[None], cfg=QUIET)[0, 0])
    assert res.states[1] == NeighbourState.TRACKED
    seq = []
    for _ in range(robot.params.lost_after):
        res = robot.update(scan_world(world, line[None], cfg=QUIET)[0, 0])
        seq.append(int(res.states[1]))
    assert seq[:-1] == [NeighbourState.COASTING] * (robot.params.lost_after - 1)
    assert seq[-1] == NeighbourState.LOST and not res.valid[1]
    res = robot.update(scan_world(world, visible[None], cfg=QUIET)[0, 0])
    assert res.states[1] == NeighbourState.RECOVERED and res.valid[1]
    np.testing.assert_allclose(res.rel[1], [1.6, 0.4], atol=0.02)


def test_identity_kept_while_neighbours_move() -> None:
    # robot 0 at the origin, neighbours swirl around it; each step is small, the total is large
    world = World.from_obstacles([])
    robot = ScanPerception([1, 2, 3], SQUARE[1:], CFG)
    rng = np.random.default_rng(3)
    for k in range(40):
        a = 0.04 * k  # 1.6 rad in total: the neighbours end far from their start bearings
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        pos = np.vstack([[0.0, 0.0], SQUARE[1:] @ rot.T])
        res = robot.update(scan_world(world, pos[None], cfg=CFG, rng=rng)[0, 0])
        assert res.valid.all()
        np.testing.assert_allclose(res.rel, pos[1:], atol=0.06)


def test_own_motion_is_compensated() -> None:
    world = World.from_obstacles([])
    robot = ScanPerception([1], np.array([[1.0, 0.0]]), QUIET)
    # the robot turns by 0.5 rad per scan: its neighbour appears to rotate the other way
    yaw = 0.0
    for _ in range(8):
        r = scan_world(world, np.array([[[0.0, 0.0], [1.0, 0.0]]]), np.array([[yaw, 0.0]]), cfg=QUIET)[0, 0]
        res = robot.update(r, own_motion=(0.0, 0.0, 0.5))
        assert res.valid[0]
        np.testing.assert_allclose(res.rel[0], np.array([np.cos(-yaw), np.sin(-yaw)]), atol=0.02)
        yaw += 0.5


def test_known_radius_fit() -> None:
    ang = np.linspace(-0.6, 0.6, 9)
    pts = np.column_stack([2.0 - 0.1 * np.cos(ang), 1.0 + 0.1 * np.sin(ang)])
    np.testing.assert_allclose(known_circle(pts, 0.1, 10), [2.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(known_circle(np.array([[1.0, 0.0]]), 0.1, 10), [1.1, 0.0])


def test_known_radius_fit_matches_a_general_least_squares_solver() -> None:
    """Noisy arcs of a 0.1 m shroud seen from the origin: the compiled Gauss–Newton lands where
    scipy's trust-region solver does from the same start (the mean return pushed outward)."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(3)
    for _ in range(20):
        c = rng.uniform(0.5, 3.0, 2) * rng.choice([-1.0, 1.0], 2)
        facing = np.arctan2(-c[1], -c[0])  # the side of the shroud that faces the sensor
        ang = facing + rng.uniform(-0.7, 0.7, 12)
        pts = c + 0.1 * np.column_stack([np.cos(ang), np.sin(ang)]) + rng.normal(0.0, 0.003, (12, 2))
        m = pts.mean(axis=0)
        start = m + 0.1 * m / np.hypot(*m)
        want = least_squares(lambda q, p=pts: np.hypot(*(p - q).T) - 0.1, start, xtol=1e-12, ftol=1e-12).x
        np.testing.assert_allclose(known_circle(pts, 0.1, 10), want, atol=1e-7)


def test_the_polyline_merge_takes_numpys_median() -> None:
    from omniform.perception.outline import _median

    rng = np.random.default_rng(0)
    v = rng.uniform(0.03, 0.2, 50)
    v[10:20] = 0.03  # ties, as the tolerances clamped at split_tol_min give
    scratch = np.empty(50)
    for a in range(0, 50, 7):
        for b in range(a, 50, 3):
            assert _median(v, a, b, scratch) == np.median(v[a : b + 1])


def test_closest_points_of_a_wall_and_a_circle_feed_the_avoidance() -> None:
    world = World.from_obstacles([
        {"segment": {"from": [-3.0, -1.5], "to": [4.0, -1.5]}},
        {"circle": {"center": [0.0, 2.5], "radius": 0.6}},
    ])
    rng = np.random.default_rng(0)
    robot = ScanPerception([], np.zeros((0, 2)), CFG)
    for cfg in (QUIET, *[CFG] * 6):
        res = robot.update(scan_world(world, np.zeros((1, 1, 2)), cfg=cfg, rng=rng)[0, 0])
        assert res.closest.shape == (2, 2)
        # nearest first: the wall at (0, −1.5), then the circle at (0, 1.9)
        tol = 1e-6 if cfg is QUIET else 0.06
        np.testing.assert_allclose(res.closest, [[0.0, -1.5], [0.0, 1.9]], atol=tol)
    # away vectors feed the controller directly: the robot is pushed away from the wall
    ux, uy = avoidance_input(res.away, 2, 1.0, 1.0, True, 0.0, 0.0, 0.0)
    assert ux == 0.0 and uy == 0.0  # both farther than 1 m
    ux, uy = avoidance_input(res.away, 2, 2.0, 1.0, True, 0.0, 0.0, 0.0)
    assert uy > 0.0  # the wall at 1.5 m pushes harder than the circle at 1.9 m


def test_robots_are_not_obstacles() -> None:
    r = scan_world(WORLD, SQUARE[None], cfg=QUIET)[0, 0]
    res = square_robot(0, QUIET).update(r)
    assert res.valid.all()
    assert res.closest.shape[0] == 3  # two circles and the wall; the three teammates are tracked


def test_clusters_merge_across_the_seam() -> None:
    world = World.from_obstacles([{"circle": {"center": [-2.0, 0.0], "radius": 0.5}}])  # behind: ±180°
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=QUIET)[0, 0]
    found = clusters(r, QUIET)
    assert len(found) == 1
    assert found[0][0] > 300 and found[0][-1] < 60  # ordered across the seam
    # a few dropouts inside a cluster are bridged
    r2 = r.copy()
    r2[[1, 2]] = np.inf
    assert len(clusters(r2, QUIET)) == 1


def test_bad_scans_and_every_kind_of_no_return() -> None:
    assert issubclass(ScanError, ValueError)
    with pytest.raises(ScanError, match="359 beams"):
        read_scan(np.ones(359), 360)
    with pytest.raises(ScanError, match="one-dimensional"):
        read_scan(np.ones((2, 180)), 360)
    # NaN, negative, −inf and 0 are no return; the input is not modified
    raw = np.full(360, 2.0)
    raw[:5] = np.nan
    raw[5:8] = -1.0
    raw[8] = -np.inf
    raw[9] = 0.0
    ang = beam_angles(CFG, body_frame=True)
    r = scan_clusters(raw, np.cos(ang), np.sin(ang), 0.0, 0.0, cluster_param_vector(CFG, ClusterParams()))[0]
    assert np.isinf(r[:10]).all() and np.isfinite(r[10:]).all()
    assert np.isnan(raw[0])
    # inf-only, empty and NaN-only scans are valid and see nothing
    robot = ScanPerception([1], np.array([[0.8, 0.0]]), CFG)
    for scan in (np.full(360, np.inf), np.array([]), [float("nan")] * 360):
        res = robot.update(scan)
        assert res.closest.shape == (0, 2) and not res.valid.any()


def test_batch_shapes() -> None:
    fast = FastPerception(2, [others(i) for i in range(4)], SQUARE, QUIET, max_obstacles=2)
    rel, valid, away, count = fast.update(scan_world(WORLD, np.stack([SQUARE, SQUARE]), cfg=QUIET))
    assert rel.shape == (2, 4, 3, 2) and valid.all() and away.shape == (2, 4, 2, 2)
    assert (count == 2).all()
    np.testing.assert_allclose(rel[1, 2], SQUARE[others(2)] - SQUARE[2], atol=0.02)
