"""Where a robot's centroid estimate is along its reference path, for DWA's path and goal terms.

Each robot keeps its own progress s_i along the path (local state). Its nearest path point is
searched only in a window around s_i, so a path that doubles back (waypoints around a square) is
not short-cut, and the progress never decreases.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control.reference import path_point


@njit(cache=True, error_model="numpy")
def point_at(path: np.ndarray, cum: np.ndarray, count: int, s: float) -> tuple[float, float]:
    """Point at arc length s of the polyline ``path[:count]`` (clamped to its ends)."""
    return path_point(path[:count], cum[:count], s)


@njit(cache=True, error_model="numpy")
def progress(
    path: np.ndarray, cum: np.ndarray, count: int, x: float, y: float, s_prev: float, ahead: float
) -> float:
    """New progress: the arc length of the nearest point to (x, y) within [s_prev, s_prev + ahead],
    never below ``s_prev``."""
    best = np.inf
    s_best = s_prev
    for k in range(count - 1):
        if cum[k + 1] < s_prev or cum[k] > s_prev + ahead:
            continue
        ax = path[k, 0]
        ay = path[k, 1]
        dx = path[k + 1, 0] - ax
        dy = path[k + 1, 1] - ay
        den = dx * dx + dy * dy
        seg = cum[k + 1] - cum[k]
        # the part of the segment at or beyond s_prev
        t_lo = min(1.0, max(0.0, (s_prev - cum[k]) / seg)) if seg > 0.0 else 0.0
        t = t_lo
        if den > 0.0:
            t = min(1.0, max(t_lo, ((x - ax) * dx + (y - ay) * dy) / den))
        s = cum[k] + t * seg
        d = (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2
        if d < best:
            best = d
            s_best = s
    return max(s_prev, min(s_best, s_prev + ahead))


@njit(cache=True, error_model="numpy")
def segment_window(cum: np.ndarray, count: int, lo: float, hi: float) -> tuple[int, int]:
    """Segments [k0, k1) of the polyline that overlap the arc-length interval [lo, hi] (at least one)."""
    k0 = 0
    while k0 < count - 2 and cum[k0 + 1] < lo:
        k0 += 1
    k1 = k0 + 1
    while k1 < count - 1 and cum[k1] <= hi:
        k1 += 1
    return k0, k1


@njit(cache=True, parallel=True, error_model="numpy")
def locate_batch(
    paths: np.ndarray,
    cums: np.ndarray,
    counts: np.ndarray,
    episode: np.ndarray,
    centroids: np.ndarray,
    active: np.ndarray,
    ahead: float,
    lookahead: float,
    reach: float,
    s: np.ndarray,
    window: np.ndarray,
    targets: np.ndarray,
) -> None:
    """For every active robot r: advance its progress s[r], its segment window and heading target.

    Args:
        paths (E, P, 2), cums (E, P), counts (E,): reference paths; episode: (R,) path of robot r.
        centroids: (R, 2) centroid estimates.
        ahead: how far the progress may jump per call (m); lookahead: target distance (m);
        reach: how far a rollout can get (m), which the window must cover.
        s (R,), window (R, 2), targets (R, 2): updated in place.
    """
    for r in prange(centroids.shape[0]):
        if not active[r]:
            continue
        e = episode[r]
        n = counts[e]
        s[r] = progress(paths[e], cums[e], n, centroids[r, 0], centroids[r, 1], s[r], ahead)
        # only what a rollout can reach: a wider window lets the goal term cut corners of the path
        k0, k1 = segment_window(cums[e], n, s[r] - 0.5, s[r] + reach + 0.5)
        window[r, 0] = k0
        window[r, 1] = k1
        targets[r, 0], targets[r, 1] = point_at(paths[e], cums[e], n, s[r] + lookahead)


def pad_paths(paths: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(E, P, 2) paths padded by repeating the last point, (E, P) arc lengths, (E,) vertex counts."""
    p = max(len(x) for x in paths)
    out = np.zeros((len(paths), p, 2))
    cum = np.zeros((len(paths), p))
    counts = np.zeros(len(paths), dtype=np.int64)
    for e, x in enumerate(paths):
        x = np.asarray(x, dtype=np.float64).reshape(-1, 2)
        out[e, : len(x)] = x
        out[e, len(x) :] = x[-1]
        c = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(x, axis=0).T))])
        cum[e, : len(x)] = c
        cum[e, len(x) :] = c[-1]
        counts[e] = len(x)
    return out, cum, counts


def polyline_length(path: np.ndarray) -> float:
    """Length of a polyline (P, 2) in m."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    return float(math.fsum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0
