"""Minimum-cost assignment of a small cost matrix (compiled): the tracker's data association
(:mod:`omniform.perception.tracking`), a Hungarian solver of its own (checked against
``scipy.optimize.linear_sum_assignment`` in the tests)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assign"]


@njit(cache=True, nogil=True, error_model="numpy")
def assign(cost: np.ndarray) -> np.ndarray:
    """Minimum-cost assignment of a (R, C) matrix: (R,) column of each row, −1 if unassigned.

    Shortest augmenting paths with potentials (the Hungarian method, O(R²C)); with R > C the
    transpose is solved. Assigns min(R, C) pairs, like ``linear_sum_assignment``.
    """
    rows, cols = cost.shape
    out = -np.ones(rows, dtype=np.int64)
    if rows == 0 or cols == 0:
        return out
    tr = rows > cols
    a = cost.T if tr else cost  # read element by element: a transposed view needs no copy
    n, m = a.shape  # n <= m
    if n == 1:
        # one row: the first cheapest column (what the augmenting path below picks)
        best = 0
        for j in range(1, m):
            if a[0, j] < a[0, best]:
                best = j
        if tr:
            out[best] = 0
        else:
            out[0] = best
        return out
    # one block of work space: u (n + 1), v and minv (m + 1) as floats, p and way (m + 1) as ints
    fw = np.zeros(n + 1 + 2 * (m + 1))
    iw = np.zeros(2 * (m + 1), dtype=np.int64)
    u = fw[: n + 1]
    v = fw[n + 1 : n + m + 2]
    minv = fw[n + m + 2 :]
    p = iw[: m + 1]  # p[j]: row (1-based) matched to column j, 0 = free
    way = iw[m + 1 :]
    used = np.empty(m + 1, dtype=np.bool_)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv[:] = np.inf
        used[:] = False
        while True:
            used[j0] = True
            i0 = p[j0]
            delta = np.inf
            j1 = 0
            for j in range(1, m + 1):
                if not used[j]:
                    cur = a[i0 - 1, j - 1] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while True:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
            if j0 == 0:
                break
    for j in range(1, m + 1):
        if p[j] > 0:
            if tr:
                out[j - 1] = p[j] - 1
            else:
                out[p[j] - 1] = j - 1
    return out
