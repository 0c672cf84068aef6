"""What is near each robot: every obstacle's closest boundary point (:func:`observe_obstacles`) and
the robots near it, as per-robot lists from a uniform cell grid (:func:`robot_pairs`).

The robot–robot terms of a step (what a robot senses of its teammates, contacts, the least
separation) only involve pairs closer than a cutoff, so the engines find those pairs in a grid of
cells at least one cutoff wide: each robot looks at its own cell and the eight around it, and the
cost per robot grows with the robots near it, not with the team. Teams of at most
:data:`ALL_PAIRS_UP_TO` robots list every pair (cheaper than the grid there), so they keep the
all-pairs results exactly.

Lists (``near``: idx (N, L) int64, dist (N, L) float, cnt (N,) int64, the grid's work arrays
cell (N,), order (N,), start (S,), all int64, and cut (1,), the cutoff they were made with, inf
for all pairs; L = max(N − 1, 1), S = 4 N + 2) hold for robot i its robots j (ascending j, so
sums over them run in the order of the all-pairs loop) and their centre distances.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812
from omniform.control.safety import params as SP  # noqa: N812
from omniform.world.geometry import closest_on_obstacles

#: teams up to this size list every pair
ALL_PAIRS_UP_TO = 32

#: Closest boundary point of every obstacle to every robot p (N, 2) into ``cp`` (N, K, 3): x, y and
#: the distance (negative inside a polygon); arguments as :func:`observe_world`.
observe_obstacles = closest_on_obstacles


@njit(cache=True, inline="always", error_model="numpy")
def pair_cutoff(prm: np.ndarray, sprm: np.ndarray) -> float:
    """The cutoff (m) the engines list pairs with: two body radii plus the farthest a robot looks
    at a teammate — ``controller.robot_safe_distance``, or the safety filter's ``range`` when it is
    on — with a hair more, so the lists hold every pair the tests ``d − 2 r ≤ reach`` accept."""
    reach = prm[P.ROBOT_SAFE]
    if sprm[SP.ENABLED] > 0.5:
        reach = max(reach, sprm[SP.RANGE])
    cut = 2.0 * prm[P.RADIUS] + max(reach, 0.0)
    return cut * (1.0 + 1e-12) + 1e-12


@njit(cache=True, inline="always", error_model="numpy")
def scoring_cutoff(cut: float, least: float) -> float:
    """The cutoff for a step's lists given the least separation seen so far (m): no less than
    that, so every pair that could lower it is listed and the scorer never needs all pairs
    (:func:`~omniform.simulation.scoring.score_step`) after the first step (``least`` still inf)."""
    return max(cut, least) if least < math.inf else cut


@njit(cache=True, nogil=True, error_model="numpy")
def new_near(n: int) -> tuple[Any, ...]:
    """The ``near`` tables for a team of ``n`` robots (module docstring)."""
    width = max(n - 1, 1)
    return (
        np.zeros((n, width), dtype=np.int64),
        np.zeros((n, width)),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(4 * n + 2, dtype=np.int64),
        np.zeros(1),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _all_pairs(p: np.ndarray, idx: np.ndarray, dist: np.ndarray, cnt: np.ndarray) -> None:
    n = p.shape[0]
    for i in range(n):
        cnt[i] = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = math.sqrt((p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2)
            idx[i, cnt[i]] = j
            dist[i, cnt[i]] = d
            cnt[i] += 1
            idx[j, cnt[j]] = i
            dist[j, cnt[j]] = d
            cnt[j] += 1


@njit(cache=True, inline="always", error_model="numpy")
def robot_pairs(p: np.ndarray, cut: float, near: tuple[Any, ...]) -> None:
    """Fill ``near`` for the positions p (N, 2): every robot j ≠ i within ``cut`` m of robot i
    (every robot for a team of at most :data:`ALL_PAIRS_UP_TO`), ascending j, with its distance."""
    idx, dist, cnt, cell, order, start, cutbuf = near
    n = p.shape[0]
    if n <= ALL_PAIRS_UP_TO:
        _all_pairs(p, idx, dist, cnt)
        cutbuf[0] = math.inf
        return
    cutbuf[0] = cut
    x0 = p[0, 0]
    y0 = p[0, 1]
    x1 = x0
    y1 = y0
    for i in range(n):
        x0 = min(x0, p[i, 0])
        y0 = min(y0, p[i, 1])
        x1 = max(x1, p[i, 0])
        y1 = max(y1, p[i, 1])
    cut2 = cut * cut
    size = max(cut, 1e-6)
    cap = start.shape[0] - 2
    nx = int((x1 - x0) / size) + 1
    ny = int((y1 - y0) / size) + 1
    while nx * ny > cap:  # a team spread far apart: coarser cells, never narrower than cut
        size *= 2.0
        nx = int((x1 - x0) / size) + 1
        ny = int((y1 - y0) / size) + 1
    # counting sort of the robots by cell (stable: ascending i within a cell)
    for c in range(nx * ny + 1):
        start[c] = 0
    for i in range(n):
        c = int((p[i, 0] - x0) / size) + nx * int((p[i, 1] - y0) / size)
        cell[i] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    for i in range(n):  # start[c] runs ahead while filling, then is put back
        order[start[cell[i]]] = i
        start[cell[i]] += 1
    for c in range(nx * ny, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    for i in range(n):
        cx = cell[i] % nx
        cy = cell[i] // nx
        m = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                c = gx + nx * gy
                for t in range(start[c], start[c + 1]):
                    j = order[t]
                    if j == i:
                        continue
                    d2 = (p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2
                    if d2 <= cut2:  # the root only for the pairs kept (cut carries a hair of slack)
                        d = math.sqrt(d2)
                        # insertion in ascending j
                        a = m
                        while a > 0 and idx[i, a - 1] > j:
                            idx[i, a] = idx[i, a - 1]
                            dist[i, a] = dist[i, a - 1]
                            a -= 1
                        idx[i, a] = j
                        dist[i, a] = d
                        m += 1
        cnt[i] = m


@njit(cache=True, inline="always", error_model="numpy")
def observe_world(
    p: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    cp: np.ndarray,
    pair: np.ndarray,
) -> None:
    """Closest boundary point of every obstacle to every robot, and robot–robot distances.

    Args:
        p: (N, 2) positions.
        kinds, circles, segs, seg_range: the world (``world.world.World``).
        off: (K, 2) obstacle displacements at this step.
        cp: (N, K, 3) output: closest point (x, y) and distance (negative inside a polygon).
        pair: (N, N) output: centre distances.
    """
    observe_obstacles(p, kinds, circles, segs, seg_range, off, cp)
    n = p.shape[0]
    for i in range(n):
        pair[i, i] = 0.0
        for j in range(i + 1, n):
            sep = math.sqrt((p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2)
            pair[i, j] = sep
            pair[j, i] = sep
