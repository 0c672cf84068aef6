"""Exact Euclidean distance transform of a grid (Felzenszwalb & Huttenlocher 2012), in numba.

The planner inflates its occupancy grid with it (the C-space of a disc footprint) and DWA turns
each robot's obstacle points into a local distance field with it. Cost O(cells), independent of
how many obstacle points were marked.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Squared distance used for "no occupied cell at all".
FAR = 1e20


@njit(cache=True, nogil=True, error_model="numpy")
def _edt_1d(f: np.ndarray, n: int, d: np.ndarray, v: np.ndarray, z: np.ndarray) -> None:
    """Lower envelope of the parabolas (q − p)² + f[p] over the finite f[p]: d[q] = min_p (...)."""
    k = -1
    for q in range(n):
        if f[q] >= FAR:
            continue
        s = -FAR
        while k >= 0:
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * q - 2.0 * p)
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        z[k] = s if k > 0 else -FAR
        z[k + 1] = FAR
    if k < 0:
        for q in range(n):
            d[q] = FAR
        return
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@njit(cache=True, nogil=True, error_model="numpy")
def squared_edt(occupied: np.ndarray, out: np.ndarray) -> None:
    """Squared distance (in cells²) from every cell centre to the nearest occupied cell centre.

    Args:
        occupied: (H, W) bool grid.
        out: (H, W) float64 output; ``FAR`` everywhere when nothing is occupied.
    """
    h, w = occupied.shape
    m = max(h, w)
    f = np.empty(m)
    d = np.empty(m)
    v = np.empty(m, dtype=np.int64)
    z = np.empty(m + 1)
    # phase 1 (Meijster et al.): along each column the distance to the nearest occupied cell is a
    # plain two-sweep scan for a binary image, no parabolas needed
    for c in range(w):
        last = -1
        for r in range(h):
            if occupied[r, c]:
                last = r
            out[r, c] = FAR if last < 0 else float(r - last)
        last = -1
        for r in range(h - 1, -1, -1):
            if occupied[r, c]:
                last = r
            if last >= 0 and last - r < out[r, c]:
                out[r, c] = float(last - r)
    for r in range(h):
        for c in range(w):
            g = out[r, c]
            f[c] = FAR if g >= FAR else g * g
        _edt_1d(f, w, d, v, z)
        for c in range(w):
            out[r, c] = d[c]


def distance_transform(occupied: np.ndarray, resolution: float = 1.0) -> np.ndarray:
    """(H, W) distance in m from each cell centre to the nearest occupied cell centre (inf if none)."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    out = np.empty(occ.shape)
    squared_edt(occ, out)
    dist = np.sqrt(out) * resolution
    dist[out >= FAR] = np.inf
    return dist


@njit(cache=True, nogil=True, error_model="numpy")
def _nearest_box(
    qx: float, qy: float, r: int, c: int, k: int, occupied: np.ndarray, extents: np.ndarray
) -> float:
    """Distance (m) from (qx, qy) to the nearest box of the occupied cells within ``k`` cells of
    cell (r, c) (Chebyshev), inf if none."""
    h, w = occupied.shape
    best = math.inf
    for rr in range(max(r - k, 0), min(r + k + 1, h)):
        for cc in range(max(c - k, 0), min(c + k + 1, w)):
            if not occupied[rr, cc]:
                continue
            dx = max(extents[0, rr, cc] - qx, qx - extents[2, rr, cc], 0.0)
            dy = max(extents[1, rr, cc] - qy, qy - extents[3, rr, cc], 0.0)
            best = min(best, math.sqrt(dx * dx + dy * dy))
    return best


@njit(cache=True, nogil=True, error_model="numpy")
def extent_clearance(
    dist: np.ndarray, occupied: np.ndarray, extents: np.ndarray, x0: float, y0: float, res: float,
    limit: float, out: np.ndarray,
) -> None:
    """Distance (m) from every cell centre to the nearest box of the points binned in a cell.

    Args:
        dist: (H, W) :func:`distance_transform` of ``occupied`` (m, inf where nothing is).
        occupied: (H, W) bool, the cells holding points.
        extents: (4, H, W) each occupied cell's box of its points, within the cell: x_lo, y_lo,
            x_hi, y_hi (m).
        x0, y0, res: the grid's lower-left corner and cell size (m).
        limit: the distance that decides (the free test's): exact wherever it can lie on either
            side of ``limit`` (m); elsewhere ``out`` holds the lower bound max(dist − res/√2, 0),
            on the same side of ``limit`` as the exact value.
        out: (H, W) float64 output.

    A box lies within its cell, so its distance is within res/√2 of the cell centre's: the nearest
    box lies at most dist + res/√2 away, in a cell whose centre is within dist + 2·res/√2, and only
    those cells are searched, for the centres with dist within res/√2 of ``limit`` (a band along
    the inflated obstacles' edge; for a 300 × 300 grid of walls 3.4 ms against the stamped map's
    0.9 ms, and 25 ms with every centre up to ``limit`` searched).
    """
    h, w = occupied.shape
    half = res / math.sqrt(2.0)
    for r in range(h):
        for c in range(w):
            low = dist[r, c] - half
            if low > limit or dist[r, c] + half <= limit:
                out[r, c] = max(low, 0.0)
                continue
            k = int((dist[r, c] + 2.0 * half) / res) + 1
            out[r, c] = _nearest_box(x0 + (c + 0.5) * res, y0 + (r + 0.5) * res, r, c, k, occupied, extents)


@njit(cache=True, nogil=True, error_model="numpy")
def points_clearance(
    q: np.ndarray, dist: np.ndarray, occupied: np.ndarray, extents: np.ndarray, x0: float, y0: float,
    res: float, limit: float, out: np.ndarray,
) -> None:
    """:func:`extent_clearance` at any points q (Q, 2) of the grid (m) instead of the cell centres:
    ``out`` (Q,) exact where it can be at most ``limit``, else a lower bound above it; a point
    off the grid gets inf.

    A point lies within res/√2 of its cell's centre, so its distance is at least dist − 2·res/√2
    and at most dist + 2·res/√2, and the nearest box's cell centre is within dist + 4·res/√2.
    """
    h, w = occupied.shape
    half = res / math.sqrt(2.0)
    for i in range(q.shape[0]):
        c = math.floor((q[i, 0] - x0) / res)
        r = math.floor((q[i, 1] - y0) / res)
        if r < 0 or r >= h or c < 0 or c >= w:
            out[i] = math.inf
            continue
        low = dist[r, c] - 2.0 * half
        if low > limit:
            out[i] = low
            continue
        k = int((dist[r, c] + 4.0 * half) / res) + 1
        out[i] = _nearest_box(q[i, 0], q[i, 1], r, c, k, occupied, extents)
