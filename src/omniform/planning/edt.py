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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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
    for c in range(w):
        for r in range(h):
            f[r] = 0.0 if occupied[r, c] else FAR
        _edt_1d(f, h, d, v, z)
        for r in range(h):
            out[r, c] = d[r]
    for r in range(h):
        for c in range(w):
            f[c] = out[r, c]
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
