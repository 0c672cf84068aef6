"""The robots near each robot (``simulation.near``): the cell grid's lists are the brute-force pairs
within the cutoff, in ascending order, for teams packed, spread out and small."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.simulation.near import ALL_PAIRS_UP_TO, new_near, robot_pairs


def _brute(p: np.ndarray, cut: float) -> list[list[tuple[int, float]]]:
    n = len(p)
    out = []
    for i in range(n):
        row = []
        for j in range(n):
            d = math.dist(p[i], p[j])
            if j != i and d <= cut:
                row.append((j, d))
        out.append(row)
    return out


def _lists(p: np.ndarray, cut: float) -> list[list[tuple[int, float]]]:
    near = new_near(len(p))
    robot_pairs(np.ascontiguousarray(p), cut, near)
    idx, dist, cnt = near[0], near[1], near[2]
    return [[(int(idx[i, k]), float(dist[i, k])) for k in range(cnt[i])] for i in range(len(p))]


@pytest.mark.parametrize(
    ("n", "side", "cut"), [(100, 10.0, 1.5), (256, 16.0, 0.9), (60, 1000.0, 2.0), (40, 2.0, 0.5)]
)
def test_grid_lists_are_the_pairs_within_the_cutoff_in_ascending_order(
    n: int, side: float, cut: float
) -> None:
    rng = np.random.default_rng(n)
    p = rng.uniform(-side / 2, side / 2, size=(n, 2))
    if side > 100:  # a few far outliers force coarser cells
        p[:3] *= 50.0
    got = _lists(p, cut)
    want = _brute(p, cut)
    for g, w in zip(got, want, strict=True):
        assert [j for j, _ in g] == [j for j, _ in w]
        np.testing.assert_allclose([d for _, d in g], [d for _, d in w], rtol=0, atol=1e-12)


def test_small_teams_list_every_pair() -> None:
    p = np.array([[0.0, 0.0], [30.0, 0.0], [0.0, 40.0]])
    got = _lists(p, 0.5)
    assert got == [[(1, 30.0), (2, 40.0)], [(0, 30.0), (2, 50.0)], [(0, 40.0), (1, 50.0)]]
    assert ALL_PAIRS_UP_TO >= 4
