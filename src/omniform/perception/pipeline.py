"""One robot's scan through the whole perception (compiled), and the batch loop over robots.

:func:`perceive_one` is the perception every backend runs, per robot and scan:

1. validation and clustering (:func:`omniform.perception.clustering.scan_clusters`);
2. neighbour tracking (:func:`omniform.perception.tracking.track_neighbours`);
3. the closest point of every other cluster's outline, nearest first
   (:func:`omniform.perception.obstacles.closest_obstacles`).

:func:`perceive_batch` runs it in parallel over episodes × robots (the simulators, through
:class:`~omniform.perception.batch.FastPerception`); a robot's own process calls it one scan at a
time (:class:`~omniform.perception.single_scan.ScanPerception`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from omniform.perception.clustering import scan_clusters
from omniform.perception.obstacles import closest_obstacles
from omniform.perception.tracking import track_neighbours

__all__ = ["perceive_batch", "perceive_one", "scan_outputs"]


@njit(cache=True, nogil=True, error_model="numpy")
def perceive_one(
    raw: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float,
    cp: np.ndarray, tp: np.ndarray, op: np.ndarray, n_tracks: int,
    prior: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray, misses: np.ndarray,
    seen: np.ndarray, yaw: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, has_nbr_motion: bool, cluster_of: np.ndarray, closest: np.ndarray,
    hyp: np.ndarray,
) -> int:
    """One robot's scan: updates its track arrays in place, writes the obstacles' closest points.

    Args:
        raw: (beams,) ranges in m as read.
        cos_b, sin_b: (beams,) cosine and sine of the beam angles in the body frame.
        mount_x, mount_y: the lidar's position in the body frame in m.
        cp, tp, op: clustering, tracking and outline parameters (:mod:`omniform.perception.params`).
        n_tracks: T, the tracks in use (rows of the track arrays).
        prior, est, vel, states, misses, seen, yaw, cluster_of: the robot's tracks
            (:mod:`omniform.perception.tracking`).
        motion, has_motion, nbr_motion, has_nbr_motion: the own and the neighbours' broadcast
            motion since the previous scan (:func:`~omniform.perception.tracking.track_neighbours`).
        closest: (M, 2) output, the closest points of the obstacle outlines, nearest first.
        hyp: (T, HYP_SLOTS, 4) the identification hypotheses (:mod:`omniform.perception.identify`).

    Returns:
        The number of obstacle clusters (the first min(M, ·) are in ``closest``).
    """
    r, px, py, order, start, nc = scan_clusters(raw, cos_b, sin_b, mount_x, mount_y, cp)
    f = start[nc] if nc > 0 else 0
    pts = np.empty((f, 2))
    rr = np.empty(f)
    for q in range(f):
        pts[q, 0] = px[order[q]]
        pts[q, 1] = py[order[q]]
        rr[q] = r[order[q]]
    is_robot = track_neighbours(
        pts, start, nc, tp, prior[:n_tracks], est[:n_tracks], vel[:n_tracks], states[:n_tracks],
        misses[:n_tracks], seen[:n_tracks], yaw, motion, has_motion, nbr_motion[:n_tracks], has_nbr_motion,
        cluster_of[:n_tracks], hyp[:n_tracks],
    )
    return closest_obstacles(pts, rr, start, nc, is_robot, op, closest)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def perceive_batch(
    ranges: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float,
    cp: np.ndarray, tp: np.ndarray, op: np.ndarray, n_tracks: np.ndarray,
    prior: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray, misses: np.ndarray,
    seen: np.ndarray, yaw: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, has_nbr_motion: bool, active: np.ndarray,
    cluster_of: np.ndarray, closest: np.ndarray, n_obstacles: np.ndarray, hyp: np.ndarray,
) -> None:
    """Every active episode's robots, in parallel over episodes × robots.

    Shapes: ranges (B, N, beams); n_tracks (N,); prior/est/vel (B, N, T, 2); states/misses/seen/
    cluster_of (B, N, T); yaw (B, N, 1); motion (B, N, 3); nbr_motion (B, N, T, 2) (the tracked
    robots' broadcast displacements, previous robot frame); active (B,); closest (B, N, M, 2);
    hyp (B, N, T, HYP_SLOTS, 4) the identification hypotheses; n_obstacles (B, N) (all obstacle
    clusters, of which the first min(M, ·) are in ``closest``).
    """
    B = ranges.shape[0]
    N = ranges.shape[1]
    for q in prange(B * N):
        b = q // N
        i = q % N
        if not active[b]:
            continue
        n_obstacles[b, i] = perceive_one(
            ranges[b, i], cos_b, sin_b, mount_x, mount_y, cp, tp, op, n_tracks[i],
            prior[b, i], est[b, i], vel[b, i], states[b, i], misses[b, i], seen[b, i], yaw[b, i],
            motion[b, i], has_motion, nbr_motion[b, i], has_nbr_motion, cluster_of[b, i], closest[b, i],
            hyp[b, i],
        )


@njit(cache=True, nogil=True, error_model="numpy")
def scan_outputs(
    est: np.ndarray, states: np.ndarray, n_tracks: np.ndarray, k_max: int, lost: int, closest: np.ndarray,
    n_obstacles: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The controller's view of a batch's perception after :func:`perceive_batch`, in new arrays.

    Args:
        est (B, N, T, 2), states (B, N, T): the tracks; n_tracks (N,) the rows in use; k_max: K,
            the neighbour slots reported; lost: the LOST state's value.
        closest: (B, N, M, 3) the obstacles' closest points and edge flags; n_obstacles (B, N).

    Returns:
        ``(rel, valid, away, count, edge)``: rel (B, N, K, 2) the estimates (0 beyond a robot's
        tracks), valid (B, N, K) not LOST, away (B, N, M, 2) = −closest point on the first
        ``count`` (B, N) = min(n_obstacles, M) rows and 0 after, edge (B, N, M) the edge flags of
        those rows.
    """
    B, N = est.shape[0], est.shape[1]
    M = closest.shape[2]
    rel = np.zeros((B, N, k_max, 2))
    valid = np.zeros((B, N, k_max), dtype=np.bool_)
    away = np.zeros((B, N, M, 2))
    count = np.empty((B, N), dtype=np.int64)
    edge = np.zeros((B, N, M), dtype=np.bool_)
    for b in range(B):
        for i in range(N):
            for k in range(min(k_max, n_tracks[i])):
                rel[b, i, k, 0] = est[b, i, k, 0]
                rel[b, i, k, 1] = est[b, i, k, 1]
                valid[b, i, k] = states[b, i, k] != lost
            c = min(n_obstacles[b, i], M)
            count[b, i] = c
            for m in range(c):
                away[b, i, m, 0] = -closest[b, i, m, 0]
                away[b, i, m, 1] = -closest[b, i, m, 1]
                edge[b, i, m] = closest[b, i, m, 2] > 0.5
    return rel, valid, away, count, edge
