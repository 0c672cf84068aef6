"""The lidar perception's quality against ground truth, one scan at a time (compiled): the
per-episode ``neighbour_*``, ``missed_neighbours``, ``false_neighbours`` and ``obstacle_*`` keys
of the run summary (:class:`~omniform.simulation.sensors.lidar_sensing.LidarSensing`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def score_scan(
    pos: np.ndarray, act: np.ndarray, nbr: np.ndarray, slot_ok: np.ndarray, slot_track: np.ndarray,
    scan_rel: np.ndarray, scan_valid: np.ndarray, false_error: float, nb_counts: np.ndarray,
    nb_sum: np.ndarray, nb_max: np.ndarray, closest: np.ndarray, score_range: float, min_range: float,
    scan_away: np.ndarray, scan_count: np.ndarray, ob_sum: np.ndarray, ob_n: np.ndarray, ob_max: np.ndarray,
) -> None:
    """Add one scan's neighbour and obstacle errors to the episodes' accumulators (in place).

    Neighbours: graph slot k of robot i (``slot_ok`` (N, K)) is teammate ``nbr[i, k]``, tracked in
    row ``slot_track[i, k]`` of the last-scan tables ``scan_rel`` (B, N, T, 2, world axes, m) and
    ``scan_valid`` (B, N, T). Per active episode (``act`` (B,)) and slot: a sample; *missed* if the
    track is not valid; *false* if valid but farther than ``false_error`` (m) from the true
    p_j − p_i (``pos`` (B, N, 2)); otherwise (a finite error) it counts in the mean and the maximum.
    ``nb_counts`` (B, 5) int: samples, missed, false, good samples, robot-scans; ``nb_sum``,
    ``nb_max`` (B,).

    Obstacles: every true closest point ``closest`` (B, N, K2, 3: x, y, distance) within
    [``min_range``, ``score_range``] is compared with the nearest of the robot's perceived points
    p_i − away (``scan_away`` (B, N, M, 2), the first ``scan_count`` (B, N) rows); none perceived
    counts its distance as the error. ``ob_sum``, ``ob_max`` (B,), ``ob_n`` (B,) int.
    """
    B, N = pos.shape[0], pos.shape[1]
    K = slot_ok.shape[1]
    K2 = closest.shape[2]
    M = scan_away.shape[2]
    for b in range(B):
        if not act[b]:
            continue
        s_nb = 0.0
        m_nb = 0.0
        s_fin = 0.0
        s_miss = 0.0
        m_ob = 0.0
        for i in range(N):
            for k in range(K):
                if not slot_ok[i, k]:
                    continue
                j = nbr[i, k]
                r = slot_track[i, k]
                ex = scan_rel[b, i, r, 0] - (pos[b, j, 0] - pos[b, i, 0])
                ey = scan_rel[b, i, r, 1] - (pos[b, j, 1] - pos[b, i, 1])
                err = math.hypot(ex, ey)
                nb_counts[b, 0] += 1
                if not scan_valid[b, i, r]:
                    nb_counts[b, 1] += 1
                elif err > false_error:
                    nb_counts[b, 2] += 1
                elif err <= false_error:  # a NaN error counts as neither (as the numpy scoring had it)
                    nb_counts[b, 3] += 1
                    s_nb += err
                    m_nb = max(m_nb, err)
            for k in range(K2):
                dist = closest[b, i, k, 2]
                if not (dist <= score_range and dist >= min_range):
                    continue
                d = np.inf
                for m in range(min(scan_count[b, i], M)):
                    px = pos[b, i, 0] - scan_away[b, i, m, 0]
                    py = pos[b, i, 1] - scan_away[b, i, m, 1]
                    d = min(d, math.hypot(px - closest[b, i, k, 0], py - closest[b, i, k, 1]))
                ob_n[b] += 1
                if math.isfinite(d):
                    s_fin += d
                else:
                    d = dist
                    s_miss += d
                m_ob = max(m_ob, d)
        nb_counts[b, 4] += N
        nb_sum[b] += s_nb
        nb_max[b] = max(nb_max[b], m_nb)
        ob_sum[b] += s_fin
        ob_sum[b] += s_miss
        ob_max[b] = max(ob_max[b], m_ob)
