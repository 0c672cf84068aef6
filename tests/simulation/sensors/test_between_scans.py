"""The compiled between-scan observation equals the numpy expressions it replaced, bit for bit; the
obstacle rows move as the half-planes they stand for (perception.obstacles.moved_away)."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.simulation.sensors.between_scans import observe_between_scans


def _numpy_reference(t, pos, act, scan_rel, scan_vel, scan_pos, scan_t, scan_away, scan_count, others_idx,
                     slot_track, slot_ok, scan_valid, compensate, broadcast, o, static):
    """LidarSensing.observe before the kernel (numpy on (B, N, N-1, 2) arrays)."""
    B = pos.shape[0]
    N = pos.shape[1]
    rel = scan_rel
    if compensate:
        moved = (pos - scan_pos)[:, :, None, :]
        tau = (t - scan_t)[:, None, None, None]
        rel = rel + scan_vel * tau - moved
        if broadcast and N > 1:
            rel = rel + (pos - scan_pos)[:, others_idx]
        point = scan_away + moved
        # a closest point's row becomes the gap to the line through it normal to the row at the scan
        nrm = np.sqrt((scan_away**2).sum(axis=-1, keepdims=True))
        safe = np.where(nrm > 0, nrm, 1.0)
        gap = np.maximum((scan_away * point).sum(axis=-1, keepdims=True) / safe, 1e-6)
        away = np.where(static[..., None] | (nrm == 0.0), point, scan_away / safe * gap)
    else:
        away = scan_away
    K = o["rel"].shape[2]
    tr = np.broadcast_to(slot_track, (B, *slot_track.shape))
    o["rel"][act] = np.take_along_axis(rel, tr[..., None], axis=2)[act][:, :, :K]
    o["rel_valid"][act] = (np.take_along_axis(scan_valid, tr, axis=2) & slot_ok[None])[act]
    o["away"][act] = away[act]
    o["away_count"][act] = scan_count[act]
    R = o["robots"].shape[2]
    v = scan_valid[:, :, :R]
    order = np.argsort(~v, axis=2, kind="stable")
    o["robots"][act] = -np.take_along_axis(rel[:, :, :R], order[..., None], axis=2)[act]
    o["robots_count"][act] = v.sum(axis=2)[act]


@pytest.mark.parametrize("compensate,broadcast,vel", [(True, True, True), (True, False, False),
                                                      (False, True, False), (True, True, False)])
def test_kernel_matches_numpy(compensate: bool, broadcast: bool, vel: bool) -> None:
    rng = np.random.default_rng(7)
    B, N, M = 5, 4, 6
    T = N - 1
    others = np.array([[j for j in range(N) if j != i] for i in range(N)], dtype=np.int64)
    # a ring graph with unequal degrees: robot 0 has three neighbours, the others two (slot padding)
    nbr = np.array([[1, 2, 3], [0, 2, 0], [1, 3, 0], [0, 2, 0]])
    cnt = np.array([3, 2, 2, 2])
    slot_track = np.zeros(nbr.shape, dtype=np.int64)
    for i in range(N):
        for k in range(cnt[i]):
            j = nbr[i, k]
            slot_track[i, k] = j if j < i else j - 1
    slot_ok = np.arange(3)[None, :] < cnt[:, None]
    pos = rng.normal(size=(B, N, 2))
    scan_pos = pos + 0.05 * rng.normal(size=(B, N, 2))
    scan_rel = rng.normal(size=(B, N, T, 2))
    scan_vel = rng.normal(size=(B, N, T, 2)) if vel else np.zeros((B, N, T, 2))
    scan_t = rng.uniform(0.0, 0.2, B)
    scan_away = rng.normal(size=(B, N, M, 2))
    scan_count = rng.integers(0, M + 1, (B, N))
    scan_valid = rng.random((B, N, T)) < 0.6
    static = rng.random((B, N, M)) < 0.3  # the scan's edge rows
    act = np.array([True, False, True, True, False])
    t = 0.31
    ref = {"rel": rng.normal(size=(B, N, 3, 2)), "rel_valid": rng.random((B, N, 3)) < 0.5,
           "away": rng.normal(size=(B, N, M, 2)), "away_count": rng.integers(0, 9, (B, N)),
           "robots": rng.normal(size=(B, N, T, 2)), "robots_count": rng.integers(0, 9, (B, N))}
    got = {k: v.copy() for k, v in ref.items()}
    before = {k: v.copy() for k, v in ref.items()}
    _numpy_reference(t, pos, act, scan_rel, scan_vel, scan_pos, scan_t, scan_away, scan_count, others,
                     slot_track, slot_ok, scan_valid, compensate, broadcast, ref, static)
    # what LidarSensing caches at the scan
    tr = np.broadcast_to(slot_track, (B, *slot_track.shape))
    slot_valid = np.take_along_axis(scan_valid, tr, axis=2) & slot_ok[None]
    order = np.ascontiguousarray(np.argsort(~scan_valid, axis=2, kind="stable"))
    count = scan_valid.sum(axis=2).astype(np.int64)
    observe_between_scans(t, pos, act, scan_rel, scan_vel, scan_pos, scan_t, scan_away, scan_count, others,
                          slot_track, slot_valid, order, count, compensate, broadcast, False,
                          np.zeros((1, 1, 1, 2)), static, *(got[k] for k in ref))
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
    for k in ref:  # inactive episodes keep their previous observation; active ones are rewritten
        np.testing.assert_array_equal(got[k][~act], before[k][~act], err_msg=k)
    assert not np.array_equal(got["rel"][act], before["rel"][act])


def test_a_wall_row_is_the_gap_to_the_wall_after_the_robot_moved() -> None:
    from omniform.perception.obstacles import MIN_GAP, moved_away

    # the wall y = 0.3 above the robot: row p − q = (0, −0.3); the robot moves by (0.1, 0.05): the
    # gap is 0.25 and the closest point slid with it (the point itself would say 0.269 m)
    np.testing.assert_allclose(moved_away(0.0, -0.3, 0.1, 0.05, False), (0.0, -0.25), atol=1e-15)
    np.testing.assert_allclose(moved_away(0.0, -0.3, 0.1, 0.05, True), (0.1, -0.25), atol=1e-15)
    # past the line: the least gap, still pointing away from the wall
    np.testing.assert_allclose(moved_away(0.0, -0.3, 0.0, 0.4, False), (0.0, -MIN_GAP), atol=1e-15)


def test_the_moved_row_is_a_lower_bound_of_the_gap_to_a_disc() -> None:
    from omniform.perception.obstacles import moved_away

    # a disc of radius 1 at the origin, the robot at 1.4 m; random moves shorter than 0.35 m (it
    # stays outside): the half-plane gap never exceeds the true gap ‖p'‖ − 1, equal along the normal
    rng = np.random.default_rng(3)
    for _ in range(500):
        a = rng.uniform(-np.pi, np.pi)
        p = 1.4 * np.array([np.cos(a), np.sin(a)])
        q = p / 1.4  # the disc's closest point
        b = rng.uniform(-np.pi, np.pi)
        m = rng.uniform(0.0, 0.35) * np.array([np.cos(b), np.sin(b)])
        gap = np.hypot(*moved_away(p[0] - q[0], p[1] - q[1], m[0], m[1], False))
        assert gap <= np.hypot(*(p + m)) - 1.0 + 1e-12
    x, y = moved_away(0.4, 0.0, 0.1, 0.0, False)
    assert (x, y) == (0.5, 0.0)
