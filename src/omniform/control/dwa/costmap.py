"""Each robot's local costmap for DWA: a distance field of its own obstacle points (thesis Fig. 4.2).

The map is a square of side ``controller.dwa.costmap_size`` centred on the robot's estimate of the
formation centroid, its corner snapped to the cell grid. The robot's remembered obstacle
observations (:mod:`.memory`) are marked into cells (:func:`mark_points`) and an exact Euclidean
distance transform gives, per cell, the distance to the nearest marked cell centre. Building it is
O(cells + points) and reading it O(1), so DWA's cost does not grow with the number of points.

The stored value is made conservative: a point anywhere in a marked cell is within res/√2 of that
cell's centre, and a query point anywhere in a cell within res/√2 of the cell's centre, so
``field = centre distance − √2·res`` never exceeds the true distance from a query point to the
nearest obstacle point. DWA's clearance, and with it eq. 3.12, therefore errs on the safe side.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.planning.edt import FAR, squared_edt

#: Clearance reported outside the local costmap, or when nothing is marked (m): unknown is free.
FREE_CLEARANCE = 1e3


def costmap_cells(size: float, resolution: float) -> int:
    """Number of cells per side of a local costmap of side ``size`` (m) and cell ``resolution`` (m)."""
    return max(10, math.ceil(size / resolution - 1e-9))


@njit(cache=True, nogil=True, error_model="numpy")
def costmap_origin(cx: float, cy: float, n: int, res: float) -> tuple[float, float]:
    """Lower-left corner (m) of the n × n map centred on (cx, cy), snapped to multiples of ``res``."""
    half = 0.5 * n * res
    return math.floor((cx - half) / res) * res, math.floor((cy - half) / res) * res


@njit(cache=True, inline="always", error_model="numpy")
def field_clearance(field: np.ndarray, x0: float, y0: float, res: float, x: float, y: float) -> float:
    """Distance-field value (m) of the cell containing (x, y); ``FREE_CLEARANCE`` outside the map."""
    c = math.floor((x - x0) / res)
    r = math.floor((y - y0) / res)
    if r < 0 or c < 0 or r >= field.shape[0] or c >= field.shape[1]:
        return FREE_CLEARANCE
    return field[r, c]


@njit(cache=True, nogil=True, error_model="numpy")
def mark_points(
    q: np.ndarray, normal: np.ndarray, shift: np.ndarray, count: int, lines: bool, x0: float, y0: float,
    res: float, occ: np.ndarray,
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
            then never shows free space where the obstacle is. A point with a zero normal is
            marked alone in either mode.
        x0, y0, res: map corner and cell size (m); occ: (H, W) bool, marked in place.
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


@njit(cache=True, nogil=True, error_model="numpy")
def observation_field(
    q: np.ndarray, normal: np.ndarray, shift: np.ndarray, counts: np.ndarray, cx: float, cy: float,
    lines: bool, res: float, field: np.ndarray, occ: np.ndarray, sq: np.ndarray,
) -> tuple[float, float]:
    """One robot's costmap from its remembered observations, centred on its centroid estimate.

    Args:
        q: (F, M, 2) obstacle points (world, m) of the robot's last F observations; normal:
            (F, M, 2) their vectors to the robot at the time; shift: (F, M) predicted approach (m,
            see :func:`mark_points`); counts: (F,) valid rows of each frame.
        cx, cy: the centroid estimate (m); lines: the ``lines`` obstacle model; res: cell size (m).
        field: (H, H) output clearance (m); occ (bool), sq (float): (H, H) work space.

    Returns:
        The map's lower-left corner (x0, y0) in m.
    """
    n = field.shape[0]
    x0, y0 = costmap_origin(cx, cy, n, res)
    occ[:, :] = False
    marked = 0
    for fr in range(q.shape[0]):
        marked += mark_points(q[fr], normal[fr], shift[fr], counts[fr], lines, x0, y0, res, occ)
    if marked == 0:
        field[:, :] = FREE_CLEARANCE
        return x0, y0
    squared_edt(occ, sq)
    margin = math.sqrt(2.0) * res
    for a in range(n):
        for b in range(n):
            v = sq[a, b]
            field[a, b] = FREE_CLEARANCE if v >= FAR else math.sqrt(v) * res - margin
    return x0, y0
