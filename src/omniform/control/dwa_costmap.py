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
        c = int(math.floor((points[m, 0] - x0) / res))
        r = int(math.floor((points[m, 1] - y0) / res))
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
