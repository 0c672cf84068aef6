"""Shortest paths on small grids against brute force, and the line-of-sight supercover."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniform.planning.search import astar, cost_to_go, descend, line_of_sight, path_length_cells, shortcut

MOVES = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]


def brute_force_shortest(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """Minimum length over every simple 8-connected path (exhaustive depth-first enumeration)."""
    h, w = free.shape
    best = math.inf
    seen = np.zeros_like(free)

    def dfs(r: int, c: int, length: float) -> None:
        nonlocal best
        if length >= best:
            return
        if (r, c) == goal:
            best = length
            return
        seen[r, c] = True
        for dr, dc in MOVES:
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and not seen[rr, cc]:
                dfs(rr, cc, length + math.hypot(dr, dc))
        seen[r, c] = False

    if free[start] and free[goal]:
        dfs(start[0], start[1], 0.0)
    return best


def check_valid(free: np.ndarray, cells: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> None:
    assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
    assert all(free[r, c] for r, c in cells)
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() <= 1 and steps.sum(axis=1).min() >= 1


@pytest.mark.parametrize("seed", range(40))
def test_astar_and_nf1_are_shortest_on_small_grids(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = rng.integers(3, 6, size=2)
    free = rng.random((h, w)) > 0.3
    start = (0, 0)
    goal = (int(h - 1), int(w - 1))
    free[start] = free[goal] = True
    expected = brute_force_shortest(free, start, goal)
    a = astar(free, *start, *goal)
    d = descend(cost_to_go(free, *goal), *start)
    if math.isinf(expected):
        assert len(a) == 0 and len(d) == 0
        return
    check_valid(free, a, start, goal)
    check_valid(free, d, start, goal)
    assert path_length_cells(a) == pytest.approx(expected, abs=1e-9)
    assert path_length_cells(d) == pytest.approx(expected, abs=1e-9)


def test_cost_to_go_matches_brute_force_everywhere() -> None:
    rng = np.random.default_rng(7)
    free = rng.random((4, 5)) > 0.25
    free[3, 4] = True
    field = cost_to_go(free, 3, 4)
    for r in range(4):
        for c in range(5):
            assert field[r, c] == pytest.approx(brute_force_shortest(free, (r, c), (3, 4)), abs=1e-9)


def _crosses_corner(dr: int, dc: int) -> bool:
    """Whether the segment between two cell centres passes exactly through a grid corner."""
    if dr == 0 or dc == 0:
        return False
    return any((2 * k + 1) * dc % (2 * dr) == dr for k in range(dr))


def test_line_of_sight_sees_exactly_the_touched_cells() -> None:
    """In sight iff no blocked cell is touched, judged by dense sampling (exact when no corner is hit)."""
    rng = np.random.default_rng(3)
    agree = 0
    for _ in range(300):
        free = rng.random((7, 7)) > 0.15
        (r0, c0), (r1, c1) = rng.integers(0, 7, size=(2, 2))
        free[r0, c0] = free[r1, c1] = True
        t = np.linspace(0.0, 1.0, 4001)
        y = r0 + 0.5 + t * (r1 - r0)
        x = c0 + 0.5 + t * (c1 - c0)
        sampled = bool(free[np.floor(y).astype(int), np.floor(x).astype(int)].all())
        los = line_of_sight(free, r0, c0, r1, c1)
        if los:
            assert sampled
        if not _crosses_corner(abs(int(r1 - r0)), abs(int(c1 - c0))):
            assert los == sampled
            agree += 1
    assert agree > 150


def test_diagonal_through_corner_blocked_by_a_side_cell() -> None:
    free = np.ones((2, 2), dtype=bool)
    free[0, 1] = False
    assert not line_of_sight(free, 0, 0, 1, 1)
    assert line_of_sight(np.ones((2, 2), dtype=bool), 0, 0, 1, 1)


def test_shortcut_is_never_longer_and_stays_free() -> None:
    free = np.ones((20, 20), dtype=bool)
    free[5:15, 10] = False
    cells = astar(free, 10, 2, 10, 18)
    short = shortcut(free, cells)
    assert path_length_cells(short) <= path_length_cells(cells) + 1e-12
    for a, b in itertools.pairwise(short):
        assert line_of_sight(free, a[0], a[1], b[0], b[1])
