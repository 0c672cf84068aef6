"""Shortest paths on an 8-connected C-space grid: Dijkstra / NF1 cost-to-go, A*, shortcuts.

Moves go to the 8 neighbours at cost 1 (straight) or √2 (diagonal), in cells. A diagonal move is
safe without checking the two side cells because free cells are defined conservatively (see
``planning.grid``). The NF1 field (Barraquand & Latombe 1991; thesis §2.1.1) is the exact
cost-to-go of this graph from every cell to the goal: it has no local minima, so steepest descent
from any reachable cell follows a shortest path, and DWA reads it as its goal cost.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

SQRT2 = math.sqrt(2.0)
DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
STEP = np.array([SQRT2, 1.0, SQRT2, 1.0, 1.0, SQRT2, 1.0, SQRT2])


@njit(cache=True, nogil=True, error_model="numpy")
def cost_to_go(free: np.ndarray, goal_r: int, goal_c: int) -> np.ndarray:
    """(H, W) shortest 8-connected path length (cells) from every cell to the goal; inf if unreachable.

    Dijkstra from the goal over free cells. Blocked cells and cells cut off from the goal are inf.
    """
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    if not free[goal_r, goal_c]:
        return dist
    dist[goal_r, goal_c] = 0.0
    heap = [(0.0, goal_r * w + goal_c)]
    while heap:
        d, idx = heapq.heappop(heap)
        r = idx // w
        c = idx - r * w
        if d > dist[r, c]:
            continue
        for k in range(8):
            rr = r + DR[k]
            cc = c + DC[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w or not free[rr, cc]:
                continue
            nd = d + STEP[k]
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                heapq.heappush(heap, (nd, rr * w + cc))
    return dist


@njit(cache=True, nogil=True, error_model="numpy")
def descend(field: np.ndarray, start_r: int, start_c: int) -> np.ndarray:
    """(P, 2) cells from the start to the goal (field 0) following the NF1 field; empty if unreachable.

    From each cell the move is to the neighbour n minimising field[n] + step, which equals the
    cell's own value for a Dijkstra field, so the path is a shortest one.
    """
    h, w = field.shape
    if not np.isfinite(field[start_r, start_c]):
        return np.zeros((0, 2), dtype=np.int64)
    out = np.empty((h * w, 2), dtype=np.int64)
    r = start_r
    c = start_c
    n = 0
    out[n, 0] = r
    out[n, 1] = c
    n += 1
    while field[r, c] > 0.0 and n < h * w:
        best = np.inf
        br = r
        bc = c
        for k in range(8):
            rr = r + DR[k]
            cc = c + DC[k]
            if 0 <= rr < h and 0 <= cc < w:
                v = field[rr, cc] + STEP[k]
                if v < best:
                    best = v
                    br = rr
                    bc = cc
        r = br
        c = bc
        out[n, 0] = r
        out[n, 1] = c
        n += 1
    return out[:n].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def astar(free: np.ndarray, start_r: int, start_c: int, goal_r: int, goal_c: int) -> np.ndarray:
    """(P, 2) cells of a shortest 8-connected path from start to goal by A*; empty if there is none.

    The octile distance is an admissible and consistent heuristic for these move costs, so the
    first expansion of the goal is optimal.
    """
    h, w = free.shape
    if not free[start_r, start_c] or not free[goal_r, goal_c]:
        return np.zeros((0, 2), dtype=np.int64)
    g = np.full((h, w), np.inf)
    parent = -np.ones((h, w), dtype=np.int64)
    closed = np.zeros((h, w), dtype=np.bool_)
    g[start_r, start_c] = 0.0
    heap = [(0.0, start_r * w + start_c)]
    found = False
    while heap:
        _, idx = heapq.heappop(heap)
        r = idx // w
        c = idx - r * w
        if closed[r, c]:
            continue
        closed[r, c] = True
        if r == goal_r and c == goal_c:
            found = True
            break
        for k in range(8):
            rr = r + DR[k]
            cc = c + DC[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w or not free[rr, cc] or closed[rr, cc]:
                continue
            ng = g[r, c] + STEP[k]
            if ng < g[rr, cc]:
                g[rr, cc] = ng
                parent[rr, cc] = idx
                dr = abs(rr - goal_r)
                dc = abs(cc - goal_c)
                hh = max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)
                heapq.heappush(heap, (ng + hh, rr * w + cc))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    rev = np.empty((h * w, 2), dtype=np.int64)
    n = 0
    idx = goal_r * w + goal_c
    while idx >= 0:
        rev[n, 0] = idx // w
        rev[n, 1] = idx - (idx // w) * w
        n += 1
        idx = parent[rev[n - 1, 0], rev[n - 1, 1]]
    out = np.empty((n, 2), dtype=np.int64)
    for k in range(n):
        out[k] = rev[n - 1 - k]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def line_of_sight(free: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """Whether every cell the segment between the two cell centres touches is free (supercover).

    Grid traversal in the style of Amanatides & Woo; where the segment passes exactly through a
    cell corner both side cells count, so the check never misses a touched cell.
    """
    h, w = free.shape
    dr = r1 - r0
    dc = c1 - c0
    n_r = abs(dr)
    n_c = abs(dc)
    sr = 1 if dr > 0 else -1
    sc = 1 if dc > 0 else -1
    r = r0
    c = c0
    if not free[r, c]:
        return False
    ir = 0
    ic = 0
    while ir < n_r or ic < n_c:
        # compare the parameter of the next horizontal and vertical crossing: (ir+½)/n_r vs (ic+½)/n_c
        lhs = (2 * ir + 1) * n_c
        rhs = (2 * ic + 1) * n_r
        if ic >= n_c or (ir < n_r and lhs < rhs):
            r += sr
            ir += 1
        elif ir >= n_r or rhs < lhs:
            c += sc
            ic += 1
        else:
            # through a corner: both side cells are touched
            if not (0 <= r + sr < h and free[r + sr, c]) or not (0 <= c + sc < w and free[r, c + sc]):
                return False
            r += sr
            c += sc
            ir += 1
            ic += 1
        if r < 0 or r >= h or c < 0 or c >= w or not free[r, c]:
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def shortcut(free: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(Q, 2) subsequence of the path ``cells`` (P, 2): from each kept cell, jump to the farthest later
    cell in line of sight. Never longer than the input, and every new segment stays in free cells."""
    p = cells.shape[0]
    keep = np.empty(p, dtype=np.int64)
    if p == 0:
        return cells.copy()
    n = 0
    i = 0
    keep[n] = 0
    n += 1
    while i < p - 1:
        j = p - 1
        while j > i + 1 and not line_of_sight(free, cells[i, 0], cells[i, 1], cells[j, 0], cells[j, 1]):
            j -= 1
        keep[n] = j
        n += 1
        i = j
    out = np.empty((n, 2), dtype=np.int64)
    for k in range(n):
        out[k] = cells[keep[k]]
    return out


def path_length_cells(cells: np.ndarray) -> float:
    """Length of a cell path in cells (Euclidean between consecutive cells)."""
    c = np.asarray(cells, dtype=float)
    if len(c) < 2:
        return 0.0
    return float(np.hypot(*np.diff(c, axis=0).T).sum())
