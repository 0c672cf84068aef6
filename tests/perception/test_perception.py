"""Perception from one scan: validation, clustering, neighbours, obstacles and the scan figure."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from omniform.control.reactive.terms import avoidance_input
from omniform.perception.clustering import ScanError, cluster_scan, validate_scan, validate_scan_stats
from omniform.perception.lidar import LidarConfig, scan_world
from omniform.perception.neighbours import NeighbourState, NeighbourTracker, fit_known_circle
from omniform.perception.pipeline import BatchPerception, perceive
from omniform.perception.plot import plot_scan
from omniform.world.world import World

os.environ.pop("DISPLAY", None)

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


def neighbour_errors(cfg: LidarConfig, scans: int) -> np.ndarray:
    rng = np.random.default_rng(42)
    trackers = [NeighbourTracker.from_formation(i, others(i), SQUARE) for i in range(4)]
    errs = []
    for _ in range(scans):
        r = scan_world(WORLD, SQUARE[None], cfg=cfg, rng=rng)[0]
        for i in range(4):
            nb = perceive(r[i], cfg, trackers[i]).neighbours
            assert nb is not None and nb.valid.all()
            errs.append(nb.rel - (SQUARE[others(i)] - SQUARE[i]))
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
    tracker = NeighbourTracker([1, 2], np.array([[0.8, 0.0], [1.6, 0.0]]))
    line = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.0]])
    states = []
    for _ in range(4):
        r = scan_world(world, line[None], cfg=QUIET)[0, 0]
        nb = perceive(r, QUIET, tracker).neighbours
        assert nb is not None
        states.append(int(nb.states[1]))
        assert nb.states[0] == NeighbourState.TRACKED
    # robot 2 was never visible behind robot 1: never valid, stale at its prior
    assert nb is not None
    assert states == [NeighbourState.LOST] * 4 and not nb.valid[1]
    np.testing.assert_allclose(nb.rel[1], np.array([1.6, 0.0]))
    # now seen once: tracked; hide it again for lost_after scans → lost; visible → recovered
    visible = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.4]])
    nb = perceive(scan_world(world, visible[None], cfg=QUIET)[0, 0], QUIET, tracker).neighbours
    assert nb is not None and nb.states[1] == NeighbourState.TRACKED
    seq = []
    for _ in range(tracker.params.lost_after):
        nb = perceive(scan_world(world, line[None], cfg=QUIET)[0, 0], QUIET, tracker).neighbours
        assert nb is not None
        seq.append(int(nb.states[1]))
    assert seq[:-1] == [NeighbourState.COASTING] * (tracker.params.lost_after - 1)
    assert seq[-1] == NeighbourState.LOST and not nb.valid[1]
    nb = perceive(scan_world(world, visible[None], cfg=QUIET)[0, 0], QUIET, tracker).neighbours
    assert nb is not None and nb.states[1] == NeighbourState.RECOVERED and nb.valid[1]
    np.testing.assert_allclose(nb.rel[1], [1.6, 0.4], atol=0.02)


def test_identity_kept_while_neighbours_move() -> None:
    # robot 0 at the origin, neighbours swirl around it; each step is small, the total is large
    world = World.from_obstacles([])
    tracker = NeighbourTracker([1, 2, 3], SQUARE[1:])
    rng = np.random.default_rng(3)
    for k in range(40):
        a = 0.04 * k  # 1.6 rad in total: the neighbours end far from their start bearings
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        pos = np.vstack([[0.0, 0.0], SQUARE[1:] @ rot.T])
        r = scan_world(world, pos[None], cfg=CFG, rng=rng)[0, 0]
        nb = perceive(r, CFG, tracker).neighbours
        assert nb is not None
        assert nb.valid.all()
        np.testing.assert_allclose(nb.rel, pos[1:], atol=0.06)


def test_own_motion_is_compensated() -> None:
    world = World.from_obstacles([])
    tracker = NeighbourTracker([1], np.array([[1.0, 0.0]]))
    # the robot turns by 0.5 rad per scan: its neighbour appears to rotate the other way
    yaw = 0.0
    for _ in range(8):
        r = scan_world(world, np.array([[[0.0, 0.0], [1.0, 0.0]]]), np.array([[yaw, 0.0]]), cfg=QUIET)[0, 0]
        est = perceive(r, QUIET, tracker, own_motion=(0.0, 0.0, 0.5)).neighbours
        assert est is not None and est.valid[0]
        np.testing.assert_allclose(est.rel[0], np.array([np.cos(-yaw), np.sin(-yaw)]), atol=0.02)
        yaw += 0.5


def test_known_radius_fit() -> None:
    ang = np.linspace(-0.6, 0.6, 9)
    pts = np.column_stack([2.0 - 0.1 * np.cos(ang), 1.0 + 0.1 * np.sin(ang)])
    np.testing.assert_allclose(fit_known_circle(pts, 0.1), [2.0, 1.0], atol=1e-6)
    single = fit_known_circle(np.array([[1.0, 0.0]]), 0.1)
    np.testing.assert_allclose(single, [1.1, 0.0])


def test_wall_is_a_segment_and_circle_is_a_circle() -> None:
    world = World.from_obstacles([
        {"segment": {"from": [-3.0, -1.5], "to": [4.0, -1.5]}},
        {"circle": {"center": [0.0, 2.5], "radius": 0.6}},
    ])
    radii = []
    rng = np.random.default_rng(0)
    for cfg in (QUIET, *[CFG] * 6):
        r = scan_world(world, np.zeros((1, 1, 2)), cfg=cfg, rng=rng)[0, 0]
        res = perceive(r, cfg)
        obs = res.obstacles
        assert obs.count == 2
        wall, circ = sorted(obs.shapes, key=lambda s: s.kind != "polyline")
        assert wall.kind == "polyline" and wall.segments.shape[0] == 1
        assert circ.kind == "circle"
        radii.append(circ.radius)
        np.testing.assert_allclose(circ.center, [0.0, 2.5], atol=0.08)
        # closest points: the wall at (0, −1.5), the circle at (0, 1.9)
        closest = obs.closest[np.argsort(obs.closest[:, 1])]
        np.testing.assert_allclose(closest, [[0.0, -1.5], [0.0, 1.9]], atol=0.06)
        if cfg is QUIET:
            np.testing.assert_allclose(closest, [[0.0, -1.5], [0.0, 1.9]], atol=1e-6)
    assert radii[0] == pytest.approx(0.6, abs=1e-6)
    assert abs(np.median(radii[1:]) - 0.6) < 0.05
    # away vectors feed the controller directly: the robot is pushed away from the circle
    ux, uy = avoidance_input(obs.away, obs.count, 1.0, 1.0, True, 0.0, 0.0, 0.0)
    assert ux == 0.0 and uy == 0.0  # both farther than 1 m
    ux, uy = avoidance_input(obs.away, obs.count, 2.0, 1.0, True, 0.0, 0.0, 0.0)
    assert uy > 0.0  # the wall at 1.5 m pushes harder than the circle at 1.9 m


def test_robots_are_not_obstacles() -> None:
    r = scan_world(WORLD, SQUARE[None], cfg=QUIET)[0, 0]
    res = perceive(r, QUIET, NeighbourTracker.from_formation(0, others(0), SQUARE))
    assert res.neighbours is not None
    assert res.obstacles.count == 3
    assert not set(res.neighbours.cluster.tolist()) & set(res.obstacles.cluster.tolist())


def test_clusters_merge_across_the_seam() -> None:
    world = World.from_obstacles([{"circle": {"center": [-2.0, 0.0], "radius": 0.5}}])  # behind: ±180°
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=QUIET)[0, 0]
    clusters = cluster_scan(r, QUIET)
    assert len(clusters) == 1
    idx = clusters[0].indices
    assert idx[0] > 300 and idx[-1] < 60  # ordered across the seam
    # a few dropouts inside a cluster are bridged
    r2 = r.copy()
    r2[[1, 2]] = np.inf
    assert len(cluster_scan(r2, QUIET)) == 1


def test_bad_scans() -> None:
    with pytest.raises(ScanError, match="359 beams"):
        validate_scan(np.ones(359), 360)
    with pytest.raises(ScanError):
        validate_scan(np.ones((2, 180)), 360)
    assert issubclass(ScanError, ValueError)
    # NaN and negative values are no return, counted
    raw = np.full(360, 2.0)
    raw[:5] = np.nan
    raw[5:8] = -1.0
    raw[8] = -np.inf
    raw[9] = 0.0
    r, stats = validate_scan_stats(raw, 360)
    assert np.isinf(r[:10]).all() and np.isfinite(r[10:]).all()
    assert (stats.nan, stats.negative, stats.out_of_range, stats.returns) == (5, 4, 1, 350)
    assert np.isnan(raw[0])  # the input is not modified
    # inf-only and empty scans are valid and give empty results
    tracker = NeighbourTracker([1], np.array([[0.8, 0.0]]))
    for scan in (np.full(360, np.inf), np.array([]), [float("nan")] * 360):
        res = perceive(scan, CFG, tracker)
        assert res.stats.empty and res.clusters == () and res.obstacles.count == 0
        assert res.obstacles.away.shape == (0, 2)
        assert res.neighbours is not None and not res.neighbours.valid.any()
    with pytest.raises(ScanError):
        perceive(np.ones(10), CFG, tracker)


def test_batch_helper_shapes() -> None:
    bp = BatchPerception(2, [others(i) for i in range(4)], SQUARE, QUIET, max_obstacles=2)
    r = scan_world(WORLD, np.stack([SQUARE, SQUARE]), cfg=QUIET)
    rel, valid, away, count = bp.update(r)
    assert rel.shape == (2, 4, 3, 2) and valid.all() and away.shape == (2, 4, 2, 2)
    assert (count == 2).all()
    np.testing.assert_allclose(rel[1, 2], SQUARE[others(2)] - SQUARE[2], atol=0.02)


def test_scan_figure_is_written_headless(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    r = scan_world(WORLD, SQUARE[None], cfg=CFG, rng=rng)[0, 0]
    res = perceive(r, CFG, NeighbourTracker.from_formation(0, others(0), SQUARE))
    out = plot_scan(r, res, tmp_path / "scan.png", CFG, title="robot 0")
    assert out.exists() and out.stat().st_size > 10_000
    out2 = plot_scan(np.full(360, np.inf), None, tmp_path / "empty.svg")
    assert out2.exists()
