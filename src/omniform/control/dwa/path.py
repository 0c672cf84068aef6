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
three of its three corners in seeds 2–5). A stop counts as passed once the progress is beyond its
arc length; reaching it moves the progress :data:`PASSED` past it.

:func:`locate` (the DWA reference) and :func:`goal_progress` (the scenario's goal polyline, what
the scorer reads) are compiled and called by the per-robot step; the padding helpers build the
tables the step reads.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from omniform.control.reference import path_point

#: How far beyond a stop's arc length the progress is put when the stop is reached (m): "passed".
PASSED = 1e-6
#: How far the progress along the DWA reference may jump per decision (m).
AHEAD = 2.0


@njit(cache=True, nogil=True, error_model="numpy")
def point_at(path: np.ndarray, cum: np.ndarray, count: int, s: float) -> tuple[float, float]:
    """Point at arc length s of the polyline ``path[:count]`` (clamped to its ends)."""
    return path_point(path[:count], cum[:count], s)


@njit(cache=True, nogil=True, error_model="numpy")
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


@njit(cache=True, nogil=True, error_model="numpy")
def pass_stops(
    path: np.ndarray, cum: np.ndarray, count: int, stops: np.ndarray, n_stops: int, x: float, y: float,
    s_prev: float, s_new: float, radius: float,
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


@njit(cache=True, nogil=True, error_model="numpy")
def segment_window(cum: np.ndarray, count: int, lo: float, hi: float) -> tuple[int, int]:
    """Segments [k0, k1) of the polyline that overlap the arc-length interval [lo, hi] (at least one)."""
    k0 = 0
    while k0 < count - 2 and cum[k0 + 1] < lo:
        k0 += 1
    k1 = k0 + 1
    while k1 < count - 1 and cum[k1] <= hi:
        k1 += 1
    return k0, k1


@njit(cache=True, nogil=True, error_model="numpy")
def locate(
    path: np.ndarray, cum: np.ndarray, count: int, stops: np.ndarray, n_stops: int, x: float, y: float,
    s: float, lookahead: float, reach: float, radius: float,
) -> tuple[float, int, int, int, float, float]:
    """One robot's place on its DWA reference at a decision.

    Args:
        path (P, 2), cum (P,), count: the reference path (padded) and its arc lengths.
        stops (Q,), n_stops: arc lengths of its stops (:func:`pad_stops`).
        x, y: the centroid estimate (m); s: the progress at the previous decision (m).
        lookahead: heading-target distance (m); reach: how far a rollout can get (m), which the
            window must cover; radius: the distance at which a stop is reached (m).

    Returns:
        (s, k0, k1, end, t_x, t_y): the new progress (at most :data:`AHEAD` further), the segments
        [k0, k1) of the goal term's window and where it ends (1 at the next stop, 2 at the path's
        end, 0 short of both), and the heading target.
    """
    s_new = progress(path, cum, count, x, y, s, AHEAD)
    s, stop = pass_stops(path, cum, count, stops, n_stops, x, y, s, s_new, radius)
    # only what a rollout can reach, and not beyond the next stop: a wider window lets the goal
    # term cut corners of the path (a segment that starts at the stop is left out)
    hi = s + reach + 0.5
    end = 0
    if stop < hi:
        end = 1 if stop < cum[count - 1] else 2
        hi = stop - 1e-9
    k0, k1 = segment_window(cum, count, s - 0.5, hi)
    tx, ty = point_at(path, cum, count, min(s + lookahead, stop))
    return s, k0, k1, end, tx, ty


@njit(cache=True, nogil=True, error_model="numpy")
def goal_progress(
    goal_path: np.ndarray, goal_cum: np.ndarray, x: float, y: float, s_prev: float, tol: float, radius: float
) -> float:
    """A robot's new progress (m) along the scenario's goal polyline ``goal_path`` (W, 2), arc lengths
    ``goal_cum`` (W,), from its centroid estimate (x, y): the nearest point at most 1 m ahead of
    ``s_prev``, but not past a waypoint the estimate has not come within ``radius`` of (the scorer's
    waypoint radius, ``control.params.waypoint_radius``: a nearest point on the next leg is no proof
    that the corner was driven); on the last leg and within the goal tolerance ``tol`` the polyline
    counts as done.

    The DWA's own reference passes a waypoint only within ``tol`` (:func:`locate`), so this
    progress, which the scorer, the re-planning and the ROS bridge read, is not held back by an
    estimate error of a few centimetres at a corner the centroid did drive."""
    n = goal_cum.shape[0]
    total = goal_cum[n - 1]
    s = progress(goal_path, goal_cum, n, x, y, s_prev, 1.0)
    s, _ = pass_stops(goal_path, goal_cum, n, goal_cum[: n - 1], n - 1, x, y, s_prev, s, radius)
    dx = x - goal_path[n - 1, 0]
    dy = y - goal_path[n - 1, 1]
    # squared by multiplication; the numpy version squared with pow, which rounds differently
    # from x·x in about 1 of 1000 cases: only a distance within an ulp of ``tol`` could tell
    if s >= total - 2.0 * tol and dx * dx + dy * dy <= tol * tol:
        s = total
    return s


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
        c = arc_lengths(x)
        cum[e, : len(x)] = c
        cum[e, len(x) :] = c[-1]
        counts[e] = len(x)
    return out, cum, counts


def arc_lengths(path: np.ndarray) -> np.ndarray:
    """(P,) arc length at each vertex of ``path`` (P, 2): ``np.cumsum`` of ``np.hypot``, as the DWA
    reference has always been measured (``control.reference.cumulative_length``, which measures the
    goal polyline, takes the root of the summed squares and may differ in the last bit)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def stop_lengths(path: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(Q,) arc lengths along ``path`` (P, 2) of the intermediate goal points: ``goals`` (W, 2)
    without the last one (the path's end), each the nearest path point at or after the previous.

    The straight reference and the planner's paths pass through every goal point, so each stop is
    the vertex at that goal.
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)[:-1]
    cum = arc_lengths(p)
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
