"""Exact Euclidean distance transform of a grid (Felzenszwalb & Huttenlocher 2012), in numba.

The planner inflates its occupancy grid with it (the C-space of a disc footprint) and DWA turns
each robot's obstacle points into a local distance field with it. Cost O(cells), independent of
how many obstacle points were marked.
"""

from __future__ import annotations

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
