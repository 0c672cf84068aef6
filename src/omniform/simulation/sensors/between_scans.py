"""The per-step part of :class:`~omniform.simulation.sensors.lidar_sensing.LidarSensing` as one compiled loop.

Between two scans a robot's observation is the last scan moved by odometry (own displacement, the
teammates' broadcast displacement, optionally their extrapolated velocity; an obstacle's closest
point as the half-plane it stands for, ``perception.obstacles.moved_away``). That is a handful of
additions per neighbour, but as numpy expressions on (B, N, N−1, 2) arrays it cost ~0.5 ms per
control step in Python overhead (gathers, masks, temporaries) — most of a MuJoCo + lidar step. This
kernel does the same arithmetic, in the same order (so the same floating-point results), in one
call. What only changes at a scan (which rows are valid, their order) is computed at the scan.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from omniform.perception.obstacles import moved_away

__all__ = ["after_scan", "observe_between_scans"]


@njit(cache=True, nogil=True)
def observe_between_scans(
    t: float, pos: np.ndarray, act: np.ndarray, scan_rel: np.ndarray, scan_vel: np.ndarray,
    scan_pos: np.ndarray, scan_t: np.ndarray, scan_away: np.ndarray, scan_count: np.ndarray,
    others_idx: np.ndarray, slot_track: np.ndarray, slot_valid: np.ndarray, order: np.ndarray,
    robots_count: np.ndarray, compensate: bool, broadcast: bool, relayed: bool, told: np.ndarray,
    scan_static: np.ndarray, o_rel: np.ndarray, o_rel_valid: np.ndarray, o_away: np.ndarray,
    o_away_count: np.ndarray, o_robots: np.ndarray, o_robots_count: np.ndarray,
) -> None:
    """Fill the observation arrays ``o_*`` of the active episodes in place.

    Args:
        t: time now (s); pos: (B, N, 2) true positions (= odometry without drift); act: (B,) bool.
        scan_rel, scan_vel: (B, N, T, 2) last scan's world-aligned p_j − p_i and tracked velocity,
            T = N − 1 tracks per robot (every other robot, ``others_idx`` (N, T)).
        scan_pos: (B, N, 2), scan_t: (B,) where / when that scan was taken.
        scan_away: (B, N, M, 2) p_i − q of the scan; scan_count: (B, N) its valid rows.
        slot_track: (N, K) track row of graph-neighbour slot k; slot_valid: (B, N, K) its validity.
        order: (B, N, R) track rows, valid first (robot–robot avoidance list); robots_count (B, N).
        compensate / broadcast: ``perception.compensate_motion`` / ``broadcast_motion``.
        relayed: the broadcast displacements are ``told`` (B, N, T, 2) (``sensors.relay``: the
            odometry messages under ``comms``) instead of the exact p_j − p_j(scan).
        scan_static: (B, N, M) the scan's edge flags of ``scan_away``: with ``compensate`` every
            other row is its obstacle's supporting half-plane, moved as the robot's gap to it
            (``perception.obstacles.moved_away``), an edge row as a point.
        o_rel (B, N, K, 2), o_rel_valid (B, N, K), o_away (B, N, M, 2), o_away_count (B, N),
        o_robots (B, N, R, 2), o_robots_count (B, N): the :class:`Observation` arrays written.
    """
    B, N = pos.shape[0], pos.shape[1]
    T = scan_rel.shape[2]
    K = min(slot_track.shape[1], o_rel.shape[2])
    M = scan_away.shape[2]
    R = min(order.shape[2], o_robots.shape[2])
    rel = np.empty((T, 2))
    for b in range(B):
        if not act[b]:
            continue
        tau = t - scan_t[b]
        for i in range(N):
            mx = pos[b, i, 0] - scan_pos[b, i, 0]
            my = pos[b, i, 1] - scan_pos[b, i, 1]
            for r in range(T):
                if compensate:  # + tracked velocity · τ (zero unless neighbour_velocity_gain > 0)
                    x = scan_rel[b, i, r, 0] + scan_vel[b, i, r, 0] * tau - mx
                    y = scan_rel[b, i, r, 1] + scan_vel[b, i, r, 1] * tau - my
                    if broadcast and N > 1 and relayed:
                        x = x + told[b, i, r, 0]
                        y = y + told[b, i, r, 1]
                    elif broadcast and N > 1:
                        j = others_idx[i, r]
                        x = x + (pos[b, j, 0] - scan_pos[b, j, 0])
                        y = y + (pos[b, j, 1] - scan_pos[b, j, 1])
                    rel[r, 0], rel[r, 1] = x, y
                else:
                    rel[r, 0], rel[r, 1] = scan_rel[b, i, r, 0], scan_rel[b, i, r, 1]
            for k in range(K):
                tr = slot_track[i, k]
                o_rel[b, i, k, 0] = rel[tr, 0]
                o_rel[b, i, k, 1] = rel[tr, 1]
                o_rel_valid[b, i, k] = slot_valid[b, i, k]
            for m in range(M):
                if compensate:  # the supporting half-plane, an edge point as a point (moved_away)
                    o_away[b, i, m, 0], o_away[b, i, m, 1] = moved_away(
                        scan_away[b, i, m, 0], scan_away[b, i, m, 1], mx, my, scan_static[b, i, m]
                    )
                else:
                    o_away[b, i, m, 0] = scan_away[b, i, m, 0]
                    o_away[b, i, m, 1] = scan_away[b, i, m, 1]
            o_away_count[b, i] = scan_count[b, i]
            if N > 1:
                o_robots_count[b, i] = robots_count[b, i]
                for r in range(R):
                    q = order[b, i, r]
                    o_robots[b, i, r, 0] = -rel[q, 0]
                    o_robots[b, i, r, 1] = -rel[q, 1]


@njit(cache=True, nogil=True)
def after_scan(
    t: float, pos: np.ndarray, yaw: np.ndarray, cos_y: np.ndarray, sin_y: np.ndarray, act: np.ndarray,
    rel: np.ndarray, valid: np.ndarray, away: np.ndarray, count: np.ndarray, edge: np.ndarray,
    states: np.ndarray, matched: np.ndarray, vel_gain: float, scan_rel: np.ndarray, scan_vel: np.ndarray,
    scan_fresh: np.ndarray, scan_valid: np.ndarray, scan_away: np.ndarray, scan_count: np.ndarray,
    scan_static: np.ndarray, scan_pos: np.ndarray, scan_yaw: np.ndarray, scan_t: np.ndarray,
    slot_track: np.ndarray, slot_ok: np.ndarray, slot_valid: np.ndarray, order: np.ndarray,
    robots_count: np.ndarray,
) -> None:
    """A scan's perception outputs into the last-scan tables of the active episodes (in place).

    Args:
        t: the scan's time (s); pos: (B, N, 2) true positions; yaw: (B, N) headings, cos_y and
            sin_y their cosines and sines (numpy's, as the other engines rotate with); act: (B,) bool.
        rel (B, N, T', 2), valid (B, N, T'), away (B, N, M, 2), count (B, N): the perception's
            outputs in each robot's frame (``FastPerception.update``), edge (B, N, M) its
            cluster-edge flags; states (B, N, ≥T') the track states, ``matched`` the states of a
            track matched at this scan.
        vel_gain: ``perception.neighbour_velocity_gain`` (0: no velocity estimate).
        scan_*: the last-scan tables of :func:`observe_between_scans` (scan_fresh (B, N, T): matched
            at that scan; scan_static (B, N, M): its edge flags; scan_yaw (B, N)), written for the
            active episodes, rows rotated into world axes.
        slot_track (N, K), slot_ok (N, K): graph-neighbour slot k's track row and whether it exists;
            slot_valid (B, N, K), order (B, N, T) (valid tracks first, each group in index order)
            and robots_count (B, N): recomputed for every episode.
    """
    B, N = pos.shape[0], pos.shape[1]
    T = rel.shape[2]
    M = scan_away.shape[2]
    for b in range(B):
        if not act[b]:
            continue
        dt = max(t - scan_t[b], 1e-9)
        for i in range(N):
            c = cos_y[b, i]
            s = sin_y[b, i]
            for r in range(T):
                x = c * rel[b, i, r, 0] - s * rel[b, i, r, 1]
                y = s * rel[b, i, r, 0] + c * rel[b, i, r, 1]
                if vel_gain > 0.0:
                    fresh = False
                    for q in range(matched.shape[0]):
                        fresh = fresh or states[b, i, r] == matched[q]
                    vx = 0.0
                    vy = 0.0
                    if fresh and scan_fresh[b, i, r]:
                        rx = ((pos[b, i, 0] + x) - (scan_pos[b, i, 0] + scan_rel[b, i, r, 0])) / dt
                        ry = ((pos[b, i, 1] + y) - (scan_pos[b, i, 1] + scan_rel[b, i, r, 1])) / dt
                        vx = vel_gain * rx + (1.0 - vel_gain) * scan_vel[b, i, r, 0]
                        vy = vel_gain * ry + (1.0 - vel_gain) * scan_vel[b, i, r, 1]
                    scan_vel[b, i, r, 0] = vx
                    scan_vel[b, i, r, 1] = vy
                    scan_fresh[b, i, r] = fresh
                scan_rel[b, i, r, 0] = x
                scan_rel[b, i, r, 1] = y
                scan_valid[b, i, r] = valid[b, i, r]
            for m in range(M):
                ax = away[b, i, m, 0]
                ay = away[b, i, m, 1]
                scan_away[b, i, m, 0] = c * ax - s * ay
                scan_away[b, i, m, 1] = s * ax + c * ay
                scan_static[b, i, m] = edge[b, i, m]
            scan_count[b, i] = count[b, i]
            scan_pos[b, i, 0] = pos[b, i, 0]
            scan_pos[b, i, 1] = pos[b, i, 1]
            scan_yaw[b, i] = yaw[b, i]
        scan_t[b] = t
    _scan_order(scan_valid, slot_track, slot_ok, slot_valid, order, robots_count)


@njit(cache=True, nogil=True, inline="always")
def _scan_order(
    scan_valid: np.ndarray, slot_track: np.ndarray, slot_ok: np.ndarray, slot_valid: np.ndarray,
    order: np.ndarray, robots_count: np.ndarray,
) -> None:
    """Every episode's graph-slot validity, valid-first track order and valid count (the last three
    tables of :func:`after_scan`) from the tracks' validity ``scan_valid`` (B, N, T)."""
    R = order.shape[2]
    for b in range(scan_valid.shape[0]):
        for i in range(scan_valid.shape[1]):
            for k in range(slot_track.shape[1]):
                slot_valid[b, i, k] = scan_valid[b, i, slot_track[i, k]] and slot_ok[i, k]
            q = 0
            for r in range(R):
                if scan_valid[b, i, r]:
                    order[b, i, q] = r
                    q += 1
            robots_count[b, i] = q
            for r in range(R):
                if not scan_valid[b, i, r]:
                    order[b, i, q] = r
                    q += 1
