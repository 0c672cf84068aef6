"""Where a robot's centroid estimate is along its reference path, for DWA's path and goal terms.

Each robot keeps its own progress s_i along the path (local state). Its nearest path point is
searched only in a window around s_i, so a path that doubles back (waypoints around a square) is
not short-cut, and the progress never decreases.

**Stops.** The goal's intermediate waypoints are stops along the path (their arc lengths,
:func:`stop_lengths`): the progress does not pass a stop until the robot's centroid estimate has
come within the pass radius of it, and neither the heading target nor the window of the goal term
reaches beyond the next stop. Without that, the nearest-point progress and a target 1.5 m ahead
moved on past a corner as soon as the centroid cut toward the next leg, and the goal term's
cost-to-go rewarded the cut (exp1-square: the centroid came no closer than 0.4–1.2 m to two or
three of its three corners in seeds 2–5). A stop counts as passed once the progress is beyond its arc length;
reaching it moves the progress :data:`PASSED` past it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control.reference import path_point

#: How far beyond a stop's arc length the progress is put when the stop is reached (m): "passed".
PASSED = 1e-6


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
def pass_stops(
    path: np.ndarray,
    cum: np.ndarray,
    count: int,
    stops: np.ndarray,
    n_stops: int,
    x: float,
    y: float,
    s_prev: float,
    s_new: float,
    radius: float,
) -> tuple[float, float]:
    """The progress after the stops, and the arc length of the next stop not yet passed.

    Args:
        path, cum, count: the polyline ``path[:count]`` and its arc lengths.
        stops: (Q,) arc lengths of the stops in order, the first ``n_stops`` valid.
        x, y: the centroid estimate; s_prev: the progress before this update (stops below it are
            passed); s_new: the progress the nearest-point search proposes.
        radius: a stop is reached when (x, y) is within this distance of its path point.

    Returns:
        (progress, next stop): ``s_new`` clipped to the next stop the estimate has not reached (or
        moved just past the stops it reached), and that stop's arc length (the path length if none).
    """
    q = 0
    while q < n_stops and stops[q] < s_prev:
        q += 1
    r2 = radius * radius
    while q < n_stops:
        px, py = point_at(path, cum, count, stops[q])
        if (x - px) * (x - px) + (y - py) * (y - py) > r2:
            break
        s_new = max(s_new, stops[q] + PASSED)
        q += 1
    total = cum[count - 1]
    if q < n_stops:
        return min(s_new, stops[q]), stops[q]
    return min(s_new, total), total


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
    stops: np.ndarray,
    n_stops: np.ndarray,
    radius: float,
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
        stops (E, Q), n_stops (E,): arc lengths of each path's stops (:func:`pad_stops`);
        radius: the distance at which a stop is reached (m).
        s (R,), targets (R, 2): updated in place; window (R, 3): the segments [k0, k1) and where
            the window ends: 1 at the next stop, 2 at the path's end, 0 short of both (in place).
    """
    for r in prange(centroids.shape[0]):
        if not active[r]:
            continue
        e = episode[r]
        n = counts[e]
        x = centroids[r, 0]
        y = centroids[r, 1]
        s_new = progress(paths[e], cums[e], n, x, y, s[r], ahead)
        s[r], stop = pass_stops(paths[e], cums[e], n, stops[e], n_stops[e], x, y, s[r], s_new, radius)
        # only what a rollout can reach, and not beyond the next stop: a wider window lets the goal
        # term cut corners of the path (a segment that starts at the stop is left out)
        hi = s[r] + reach + 0.5
        end = 0
        if stop < hi:
            end = 1 if stop < cums[e, n - 1] else 2
            hi = stop - 1e-9
        k0, k1 = segment_window(cums[e], n, s[r] - 0.5, hi)
        window[r, 0] = k0
        window[r, 1] = k1
        window[r, 2] = end
        targets[r, 0], targets[r, 1] = point_at(paths[e], cums[e], n, min(s[r] + lookahead, stop))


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


def stop_lengths(path: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(Q,) arc lengths along ``path`` (P, 2) of the intermediate goal points: ``goals`` (W, 2)
    without the last one (the path's end), each the nearest path point at or after the previous.

    The straight reference and the planner's paths pass through every goal point, so each stop is
    the vertex at that goal.
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)[:-1]
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    out = np.zeros(len(g))
    k_from = 0
    for q, (gx, gy) in enumerate(g):
        best = np.inf
        for k in range(k_from, max(len(p) - 1, 1)):
            a = p[k]
            b = p[min(k + 1, len(p) - 1)]
            d = b - a
            den = float(d @ d)
            t = 0.0 if den <= 0.0 else min(1.0, max(0.0, float(((gx, gy) - a) @ d) / den))
            dist = float(np.hypot(gx - a[0] - t * d[0], gy - a[1] - t * d[1]))
            if dist < best - 1e-12:
                best = dist
                out[q] = cum[k] + t * (cum[min(k + 1, len(p) - 1)] - cum[k])
                k_from = k
    return out


def pad_stops(stops: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(E, Q) stop arc lengths padded with +inf (at least one column) and (E,) their counts."""
    q = max([len(x) for x in stops] + [1])
    out = np.full((len(stops), q), np.inf)
    counts = np.zeros(len(stops), dtype=np.int64)
    for e, x in enumerate(stops):
        out[e, : len(x)] = x
        counts[e] = len(x)
    return out, counts


def polyline_length(path: np.ndarray) -> float:
    """Length of a polyline (P, 2) in m."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    return float(math.fsum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0
