"""Each robot's local costmap for DWA: a distance field of its own obstacle points (thesis Fig. 4.2).

The map is a square of side ``size`` centred on the robot's estimate of the formation centroid,
its corner snapped to the cell grid. Obstacle points are binned into cells and an exact Euclidean
distance transform gives, per cell, the distance to the nearest occupied cell centre. Building it
is O(cells + points) and reading it O(1), so DWA's cost does not grow with the number of points.

The stored value is made conservative: a point anywhere in an occupied cell is within res/√2 of
that cell's centre, and a query point anywhere in a cell within res/√2 of the cell's centre, so
``field = centre distance − √2·res`` never exceeds the true distance from a query point to the
nearest obstacle point. DWA's clearance, and with it eq. 3.12, therefore errs on the safe side.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control.dwa import FREE_CLEARANCE
from omniform.planning.edt import FAR, squared_edt


def costmap_cells(size: float, resolution: float) -> int:
    """Number of cells per side of a local costmap."""
    return max(10, math.ceil(size / resolution - 1e-9))


@njit(cache=True, error_model="numpy")
def costmap_origin(cx: float, cy: float, n: int, res: float) -> tuple[float, float]:
    """Lower-left corner of the n × n map centred on (cx, cy), snapped to multiples of ``res``."""
    half = 0.5 * n * res
    return math.floor((cx - half) / res) * res, math.floor((cy - half) / res) * res


@njit(cache=True, error_model="numpy")
def build_field(
    points: np.ndarray,
    count: int,
    x0: float,
    y0: float,
    res: float,
    occ: np.ndarray,
    sq: np.ndarray,
    out: np.ndarray,
) -> None:
    """Conservative clearance field (m) of obstacle points on the grid with corner (x0, y0).

    Args:
        points: (M, 2) obstacle points in world coordinates (the first ``count`` are used).
        occ, sq: (H, W) scratch arrays (bool, float64).
        out: (H, W) output; ``FREE_CLEARANCE`` when no point lies in the map.
    """
    h, w = occ.shape
    occ[:, :] = False
    marked = 0
    for m in range(count):
        c = math.floor((points[m, 0] - x0) / res)
        r = math.floor((points[m, 1] - y0) / res)
        if 0 <= r < h and 0 <= c < w:
            occ[r, c] = True
            marked += 1
    if marked == 0:
        out[:, :] = FREE_CLEARANCE
        return
    squared_edt(occ, sq)
    margin = math.sqrt(2.0) * res
    for r in range(h):
        for c in range(w):
            v = sq[r, c]
            out[r, c] = FREE_CLEARANCE if v >= FAR else math.sqrt(v) * res - margin


@njit(cache=True, parallel=True, error_model="numpy")
def build_fields(
    points: np.ndarray,
    counts: np.ndarray,
    centroids: np.ndarray,
    res: float,
    active: np.ndarray,
    origins: np.ndarray,
    fields: np.ndarray,
    occ: np.ndarray,
    sq: np.ndarray,
) -> None:
    """:func:`build_field` for R robots in parallel, each centred on its centroid estimate.

    Args:
        points: (R, M, 2) world obstacle points per robot; counts: (R,).
        centroids: (R, 2) centroid estimates; active: (R,) bool, which robots to rebuild.
        origins: (R, 2) output corners; fields: (R, H, W) output; occ, sq: (R, H, W) scratch.
    """
    n = fields.shape[1]
    for r in prange(points.shape[0]):
        if not active[r]:
            continue
        x0, y0 = costmap_origin(centroids[r, 0], centroids[r, 1], n, res)
        origins[r, 0] = x0
        origins[r, 1] = y0
        build_field(points[r], counts[r], x0, y0, res, occ[r], sq[r], fields[r])


@njit(cache=True, error_model="numpy")
def mark_points(
    q: np.ndarray,
    normal: np.ndarray,
    shift: np.ndarray,
    count: int,
    lines: bool,
    x0: float,
    y0: float,
    res: float,
    occ: np.ndarray,
) -> int:
    """Mark obstacle points in a costmap; returns the number of marked samples.

    Args:
        q: (M, 2) obstacle points in world coordinates (first ``count`` rows).
        normal: (M, 2) for each point the vector p_i − q from it to the robot that sensed it.
        shift: (M,) how far (m) the point is predicted to come toward the robot (a moving obstacle):
            the mark is swept over that distance along the normal.
        lines: mark each point's support line instead of the point. For the closest point q of a
            convex obstacle (circle, convex polygon, wall segment) the whole obstacle satisfies
            (x − q)·(p_i − q) ≤ 0, so the line through q normal to p_i − q bounds it: the map
            then never shows free space where the obstacle is.
        x0, y0, res: map corner and cell size; occ: (H, W) bool, marked in place.
    """
    h, w = occ.shape
    span = math.sqrt(2.0) * max(h, w) * res
    n_line = int(span / (0.5 * res)) + 1
    marked = 0
    for m in range(count):
        qx = q[m, 0]
        qy = q[m, 1]
        nrm = math.sqrt(normal[m, 0] ** 2 + normal[m, 1] ** 2)
        if not lines or nrm < 1e-12:
            c = math.floor((qx - x0) / res)
            r = math.floor((qy - y0) / res)
            if 0 <= r < h and 0 <= c < w:
                occ[r, c] = True
                marked += 1
            continue
        ux = normal[m, 0] / nrm
        uy = normal[m, 1] / nrm
        n_sweep = int(max(shift[m], 0.0) / (0.5 * res))
        for j in range(n_sweep + 1):
            ox = qx + ux * j * 0.5 * res
            oy = qy + uy * j * 0.5 * res
            for k in range(-n_line, n_line + 1):
                c = math.floor((ox - uy * k * 0.5 * res - x0) / res)
                r = math.floor((oy + ux * k * 0.5 * res - y0) / res)
                if 0 <= r < h and 0 <= c < w:
                    occ[r, c] = True
                    marked += 1
    return marked


@njit(cache=True, parallel=True, error_model="numpy")
def build_observation_fields(
    q: np.ndarray,
    normal: np.ndarray,
    shift: np.ndarray,
    counts: np.ndarray,
    centroids: np.ndarray,
    lines: bool,
    res: float,
    active: np.ndarray,
    origins: np.ndarray,
    fields: np.ndarray,
    occ: np.ndarray,
    sq: np.ndarray,
) -> None:
    """Every active robot's costmap from its own remembered observations, centred on its centroid
    estimate.

    Args:
        q: (R, F, M, 2) obstacle points in world coordinates of the robot's last F observations;
            normal: (R, F, M, 2) their vectors to the robot at the time; shift: (R, F, M) predicted
            approach (m, see :func:`mark_points`); counts: (R, F) valid rows.
        centroids: (R, 2) centroid estimates; active: (R,) bool.
        origins: (R, 2), fields: (R, H, W) outputs; occ, sq: (R, H, W) scratch.
    """
    n = fields.shape[1]
    margin = math.sqrt(2.0) * res
    for r in prange(q.shape[0]):
        if not active[r]:
            continue
        x0, y0 = costmap_origin(centroids[r, 0], centroids[r, 1], n, res)
        origins[r, 0] = x0
        origins[r, 1] = y0
        o = occ[r]
        o[:, :] = False
        marked = 0
        for fr in range(q.shape[1]):
            marked += mark_points(q[r, fr], normal[r, fr], shift[r, fr], counts[r, fr], lines, x0, y0, res, o)
        f = fields[r]
        if marked == 0:
            f[:, :] = FREE_CLEARANCE
            continue
        s = sq[r]
        squared_edt(o, s)
        for a in range(n):
            for b in range(n):
                v = s[a, b]
                f[a, b] = FREE_CLEARANCE if v >= FAR else math.sqrt(v) * res - margin
