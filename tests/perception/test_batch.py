"""The batched perception (perception/batch.py, pipeline.py, tracking.py, obstacles.py) against the
numpy reference (tests/perception/reference)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from tests.perception.reference import BatchPerception, cluster_scan, fit_obstacle, validate_scan_stats

from omniform.perception import FastPerception, LidarConfig, NeighbourState, ObstacleParams, TrackerParams
from omniform.perception.obstacles import obstacle_closest
from omniform.perception.params import obstacle_param_vector
from omniform.perception.tracking import assign
from omniform.simulation.sensors.lidar import episode_seeds, scan_world
from omniform.world.world import World

CFG = LidarConfig()
QUIET = CFG.noiseless()
SQUARE = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])
CLUTTER = World.from_obstacles([
    {"circle": {"center": [2.5, 1.0], "radius": 0.5}},
    {"circle": {"center": [-2.0, 2.5], "radius": 0.3}},
    {"circle": {"center": [1.0, -1.2], "radius": 0.25}},
    {"polygon": [[-1.0, 3.0], [0.0, 3.0], [0.0, 4.0], [-1.0, 4.0]]},
    {"polygon": [[-2.5, -1.0], [-1.6, -0.4], [-2.2, 0.3]]},
    {"segment": {"from": [-6.0, -3.0], "to": [8.0, -3.0]}},
    {"segment": {"from": [-4.0, -3.0], "to": [-4.0, 7.0]}},
])


def others(i: int, n: int = 4) -> list[int]:
    return [j for j in range(n) if j != i]


def compare_runs(cfg: LidarConfig, world: World, episodes: int, steps: int, seed: int,
                 with_motion: bool, params: ObstacleParams | None = None) -> int:
    """Run both implementations side by side on the same scans; return the number of checks."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.8, 0.8, size=(episodes, 1, 2))
    pos = centre + SQUARE[None] + rng.normal(0.0, 0.05, size=(episodes, 4, 2))
    yaw = rng.uniform(-np.pi, np.pi, size=(episodes, 4))
    vel = rng.normal(0.0, 0.08, size=(episodes, 4, 2))  # per scan: neighbours drift apart
    spin = rng.normal(0.0, 0.1, size=(episodes, 4))
    nb = [others(i) for i in range(4)]
    kw = {"headings": yaw, "max_obstacles": 6, "obstacle_params": params, "start": pos}
    fast = FastPerception(episodes, nb, SQUARE, cfg, **kw)  # type: ignore[arg-type]
    ref = BatchPerception(episodes, nb, SQUARE, cfg, **kw)  # type: ignore[arg-type]
    seeds = episode_seeds(rng, episodes)
    checks = 0
    for k in range(steps):
        r = scan_world(world, pos, yaw, cfg=cfg, seeds=seeds, step=k)
        motion = None
        if with_motion and k > 0:
            motion = np.zeros((episodes, 4, 3))
            d = vel  # the world displacement since the last scan, in the previous robot frame
            c, s = np.cos(yaw - spin), np.sin(yaw - spin)
            motion[..., 0] = c * d[..., 0] + s * d[..., 1]
            motion[..., 1] = -s * d[..., 0] + c * d[..., 1]
            motion[..., 2] = spin
        got = fast.update(r, motion)
        want = ref.update(r, motion)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g.astype(float), w.astype(float), atol=1e-9, rtol=0)
        states = np.array([[tr.states for tr in row] for row in ref.trackers])
        np.testing.assert_array_equal(fast.states, states)
        checks += 1
        pos = pos + vel
        yaw = yaw + spin
    return checks


def test_same_neighbours_and_obstacles_as_perceive_with_noise() -> None:
    assert compare_runs(CFG, CLUTTER, episodes=24, steps=6, seed=0, with_motion=False) == 6


def test_same_results_with_own_motion_and_fits_everywhere() -> None:
    # fit_range inf: every cluster's outline is fitted in both implementations
    compare_runs(CFG, CLUTTER, episodes=16, steps=6, seed=1, with_motion=True, params=ObstacleParams())


def test_same_results_with_a_partial_fit_range_and_no_noise() -> None:
    compare_runs(QUIET, CLUTTER, episodes=12, steps=4, seed=2, with_motion=True,
                 params=ObstacleParams(fit_range=2.0))


def test_obstacle_closest_point_matches_fit_obstacle_per_cluster() -> None:
    rng = np.random.default_rng(5)
    op = obstacle_param_vector(ObstacleParams())
    kinds: set[str] = set()
    n = 0
    for _ in range(30):
        p = rng.uniform(-1.5, 1.5, size=(1, 1, 2))
        r = scan_world(CLUTTER, p, rng.uniform(-3, 3, size=(1, 1)), cfg=CFG, rng=rng)[0, 0]
        r, _ = validate_scan_stats(r, CFG.beams, CFG.min_range, CFG.max_range)
        for c in cluster_scan(r, CFG):
            shape, want = fit_obstacle(c)
            got = obstacle_closest(np.ascontiguousarray(c.points), np.ascontiguousarray(c.ranges), op)
            np.testing.assert_allclose(got, want, atol=1e-9)
            kinds.add(shape.kind)
            n += 1
    assert kinds == {"circle", "polyline", "point"} and n > 200


def test_edge_scans_nan_negative_inf_only_and_wrap() -> None:
    cfg = QUIET
    world = World.from_obstacles([{"circle": {"center": [-2.0, 0.0], "radius": 0.5}}])  # across ±180°
    r = scan_world(world, SQUARE[None], cfg=cfg)
    bad = r.copy()
    bad[0, 0, 10:20] = np.nan
    bad[0, 1, 30:40] = -1.0
    bad[0, 2] = np.inf  # inf-only: nothing seen
    bad[0, 3, ::2] = 0.0
    for scans in (r, bad):
        fast = FastPerception(1, [others(i) for i in range(4)], SQUARE, cfg)
        ref = BatchPerception(1, [others(i) for i in range(4)], SQUARE, cfg)
        for g, w in zip(fast.update(scans), ref.update(scans), strict=True):
            np.testing.assert_allclose(g.astype(float), w.astype(float), atol=1e-9)
    assert not fast.update(bad)[1][0, 2].any()  # the blind robot sees no neighbour
    # a robot inside a ring (one cluster all around) and a wrong-shaped input
    ring = World.from_obstacles([{"circle": {"center": [0.0, 0.0], "radius": 3.0}}])
    rr = scan_world(ring, np.zeros((1, 1, 2)), cfg=cfg)
    f1 = FastPerception(1, [[]], np.zeros((1, 2)), cfg)
    b1 = BatchPerception(1, [[]], np.zeros((1, 2)), cfg)
    _, _, away_f, cnt_f = f1.update(rr)
    _, _, away_b, cnt_b = b1.update(rr)
    assert cnt_f[0, 0] == cnt_b[0, 0] == 1
    # every point of the ring is (to rounding) equally close: compare distances, not which point
    np.testing.assert_allclose(np.hypot(*away_f[0, 0, 0]), np.hypot(*away_b[0, 0, 0]), atol=1e-9)
    # the polyline's chords cut the ring by up to its split tolerance (3 % of 3 m)
    assert 3.0 - 0.09 <= np.hypot(*away_f[0, 0, 0]) <= 3.0 + 1e-9
    with pytest.raises(ValueError, match="ranges must be"):
        f1.update(np.ones((1, 1, 359)))


def test_lost_and_recovered_states_in_the_compiled_tracker() -> None:
    world = World.from_obstacles([])
    line = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.0]])
    visible = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.4]])
    fast = FastPerception(1, [[1, 2], [0, 2], [0, 1]], line, QUIET, tracker_params=TrackerParams())
    seq = []
    for pos in [visible, line, line, line, visible]:
        rel, valid, _, _ = fast.update(scan_world(world, pos[None], cfg=QUIET))
        seq.append(int(fast.states[0, 0, 1]))
    assert seq == [NeighbourState.TRACKED, NeighbourState.COASTING, NeighbourState.COASTING,
                   NeighbourState.LOST, NeighbourState.RECOVERED]
    np.testing.assert_allclose(rel[0, 0, 1], [1.6, 0.4], atol=1e-9)
    assert valid[0, 0].all()


def test_noise_free_centres_within_2_cm_and_noisy_within_5_cm() -> None:
    for cfg, limit in ((QUIET, 0.02), (CFG, 0.05)):
        rng = np.random.default_rng(9)
        fast = FastPerception(50, [others(i) for i in range(4)], SQUARE, cfg)
        pos = np.broadcast_to(SQUARE, (50, 4, 2))
        errs = []
        for k in range(8):
            rel, valid, _, _ = fast.update(scan_world(CLUTTER, pos + 0.0, cfg=cfg, rng=rng, step=k))
            assert valid.all()
            truth = np.stack([SQUARE[others(i)] - SQUARE[i] for i in range(4)])
            errs.append(np.hypot(*(rel - truth[None]).transpose(3, 0, 1, 2)))
        e = np.array(errs)
        assert e.mean() < limit and e.max() < 2 * limit


@pytest.mark.parametrize("shape", [(3, 5), (5, 3), (4, 4), (1, 6), (6, 1)])
def test_assignment_is_optimal(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    for _ in range(50):
        cost = rng.uniform(0.0, 1.0, size=shape)
        cost[rng.random(shape) < 0.3] = 1e9  # infeasible pairs, as the tracker builds them
        col = assign(cost)
        r, c = linear_sum_assignment(cost)
        assert (col >= 0).sum() == min(shape)
        assert len(set(col[col >= 0].tolist())) == (col >= 0).sum()
        got = cost[np.flatnonzero(col >= 0), col[col >= 0]].sum()
        assert got == pytest.approx(cost[r, c].sum(), rel=1e-12)


def _hidden_teammate_run(
    perception: FastPerception | BatchPerception, broadcast: bool, told: bool = True
) -> tuple[list[int], list[float]]:
    """Robot 1 walks behind a wall (x = 1, y 0.25–1.5) and out again, 0.55–0.63 m per scan, while a
    robot-sized post stands 0.35 m from where it was last seen; robot 0 stays at the origin.
    Returns robot 0's track states of robot 1 and its position error at every scan. ``told`` False:
    the broadcast arrives with NaN rows (robot 1 told nothing)."""
    world = World.from_obstacles([
        {"segment": {"from": [1.0, 0.25], "to": [1.0, 1.5]}},
        {"circle": {"center": [1.5, -0.35], "radius": 0.1}},  # the decoy: as small as a shroud
    ])
    path = np.array([[1.5, 0.0], [1.5, 0.55], [1.5, 1.1], [1.5, 1.65], [1.2, 2.2]])
    states, errors = [], []
    for k, p1 in enumerate(path):
        pos = np.array([[[0.0, 0.0], p1]])
        motion = np.zeros((1, 2, 3)) if k else None
        nm = None
        if broadcast and k:
            d = p1 - path[k - 1]  # robot 1's odometry, world = robot 0's frame (yaw 0)
            nm = np.array([[[[d[0], d[1]]], [[0.0, 0.0]]]])  # (B, N, K, 2)
            if not told:
                nm[0, 0, 0] = np.nan
        rel, valid, _, _ = perception.update(scan_world(world, pos, cfg=QUIET, step=k), motion,
                                             neighbour_motion=nm)
        st = (perception.states[0, 0, 0] if isinstance(perception, FastPerception)
              else perception.trackers[0][0].states[0])
        states.append(int(st))
        errors.append(float(np.hypot(*(rel[0, 0, 0] - p1))) if valid[0, 0, 0] else np.nan)
    return states, errors


@pytest.mark.parametrize("kind", [FastPerception, BatchPerception])
def test_broadcast_motion_keeps_a_hidden_teammate_off_a_robot_sized_obstacle(kind: type) -> None:
    line = np.array([[0.0, 0.0], [1.5, 0.0]])
    nb = [[1], [0]]
    # without the teammate's odometry its prediction stays put and the post is taken for it
    states, errors = _hidden_teammate_run(kind(1, nb, line, QUIET), broadcast=False)
    assert states[1] == NeighbourState.TRACKED and errors[1] > 0.5
    # a NaN row is "told nothing": the same as no broadcast at all, to the last bit
    nan_states, nan_errors = _hidden_teammate_run(kind(1, nb, line, QUIET), broadcast=True, told=False)
    assert nan_states == states
    np.testing.assert_array_equal(nan_errors, errors)
    # with it, the track coasts along the hidden path, is LOST at the dead-reckoned position
    # (not valid) and recovered exactly where robot 1 comes out
    states, errors = _hidden_teammate_run(kind(1, nb, line, QUIET), broadcast=True)
    assert states == [NeighbourState.TRACKED, NeighbourState.COASTING, NeighbourState.COASTING,
                      NeighbourState.LOST, NeighbourState.RECOVERED]
    assert errors[0] < 0.02 and errors[4] < 0.02
    # coasting predicts with the last scan's velocity estimate (zero at first), then dead reckoning
    assert all(np.isnan(e) or e < 0.6 for e in errors)


def test_same_results_with_broadcast_neighbour_motion() -> None:
    rng = np.random.default_rng(4)
    B = 12
    centre = rng.uniform(-0.8, 0.8, size=(B, 1, 2))
    pos = centre + SQUARE[None] + rng.normal(0.0, 0.05, size=(B, 4, 2))
    yaw = rng.uniform(-np.pi, np.pi, size=(B, 4))
    nb = [others(i) for i in range(4)]
    kw = {"headings": yaw, "max_obstacles": 6, "start": pos}
    fast = FastPerception(B, nb, SQUARE, CFG, **kw)  # type: ignore[arg-type]
    ref = BatchPerception(B, nb, SQUARE, CFG, **kw)  # type: ignore[arg-type]
    seeds = episode_seeds(rng, B)
    idx = np.array(nb)
    lost_seen = 0
    for k in range(8):
        motion = nm = None
        if k:
            vel = rng.normal(0.0, 0.15, size=(B, 4, 2))
            pos = pos + vel
            c, s = np.cos(yaw), np.sin(yaw)  # no rotation: previous frame = current frame
            motion = np.zeros((B, 4, 3))
            motion[..., 0] = c * vel[..., 0] + s * vel[..., 1]
            motion[..., 1] = -s * vel[..., 0] + c * vel[..., 1]
            dj = vel[:, idx]  # (B, 4, 3, 2)
            nm = np.stack([c[..., None] * dj[..., 0] + s[..., None] * dj[..., 1],
                           -s[..., None] * dj[..., 0] + c[..., None] * dj[..., 1]], axis=-1)
            nm[rng.random((B, 4, 3)) < 0.3] = np.nan  # some teammates told nothing this scan
        r = scan_world(CLUTTER, pos, yaw, cfg=CFG, seeds=seeds, step=k)
        got = fast.update(r, motion, neighbour_motion=nm)
        want = ref.update(r, motion, neighbour_motion=nm)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g.astype(float), w.astype(float), atol=1e-9, rtol=0)
        states = np.array([[tr.states for tr in row] for row in ref.trackers])
        np.testing.assert_array_equal(fast.states, states)
        lost_seen += int(((fast.states == NeighbourState.LOST) & fast.seen).sum())
    assert lost_seen > 0  # the dead-reckoned re-acquisition path was exercised
    with pytest.raises(ValueError, match="neighbour_motion must be"):
        fast.update(r, motion, neighbour_motion=np.zeros((B, 4, 2, 2)))


@pytest.mark.parametrize("kind", [FastPerception, BatchPerception])
def test_broadcast_odometry_averages_the_range_noise(kind: type) -> None:
    """With the teammate's odometry, a track blends its dead-reckoned estimate with each new
    measurement (odometry_gain g): for independent per-scan errors of variance σ² the steady-state
    error variance is g/(2−g)·σ² (1/3 at g = 0.5), measured here against g = 1 (the raw fits) on
    the very same noisy scans; no bias is added."""
    B, steps = 48, 40
    nb = [[1], [0]]
    line = np.array([[0.0, 0.0], [1.5, 0.0]])
    seeds = episode_seeds(np.random.default_rng(11), B)
    errs = {}
    for gain in (0.5, 1.0):
        tp = TrackerParams(odometry_gain=gain)
        perception = kind(B, nb, line, CFG, tracker_params=tp)
        e = []
        for k in range(steps):
            a = 0.05 * k  # robot 1 circles robot 0 at 1.5 m, 7.5 cm per scan; robot 0 stands still
            p1 = 1.5 * np.array([np.cos(a), np.sin(a)])
            pos = np.broadcast_to(np.array([[0.0, 0.0], p1]), (B, 2, 2)).copy()
            motion = nm = None
            if k:
                motion = np.zeros((B, 2, 3))
                d = p1 - 1.5 * np.array([np.cos(a - 0.05), np.sin(a - 0.05)])
                motion[:, 1, :2] = d  # yaw 0: every robot frame is world-aligned
                nm = np.zeros((B, 2, 1, 2))
                nm[:, 0, 0] = d  # robot 0 is told robot 1's displacement; robot 0 stands still
            r = scan_world(World.from_obstacles([]), pos, cfg=CFG, seeds=seeds, step=k)
            rel, valid, _, _ = perception.update(r, motion, neighbour_motion=nm)
            assert valid[:, 0, 0].all()
            if k >= 10:  # past the filter's start-up
                e.append(rel[:, 0, 0] - p1)
        errs[gain] = np.array(e)  # (steps − 10, B, 2)
    raw = float(np.mean(np.sum(errs[1.0] ** 2, axis=-1)))
    smooth = float(np.mean(np.sum(errs[0.5] ** 2, axis=-1)))
    assert 0.0 < raw < 0.01**2  # the raw fits: millimetres at 1.5 m with 1 % range noise
    print(f"error variance ratio {smooth / raw:.3f} (theory 1/3), raw rms {raw ** 0.5 * 1e3:.2f} mm")
    assert 0.22 < smooth / raw < 0.45  # theory 1/3
    assert float(np.hypot(*errs[0.5].reshape(-1, 2).mean(axis=0))) < 1e-3
