"""Formations from a shape and graphs from a rule (formation/shapes.py), against hand geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniform.formation.shapes import graph_edges, is_rigid, rigidity_rank, shape_positions


def _nearest(p: np.ndarray) -> np.ndarray:
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def test_grid_rows_of_columns_spacing_apart_centred() -> None:
    p = shape_positions("grid", 6, 0.5, columns=3)
    want = np.array([[0, 0], [0.5, 0], [1.0, 0], [0, -0.5], [0.5, -0.5], [1.0, -0.5]])
    np.testing.assert_allclose(p, want - want.mean(axis=0), atol=1e-12)
    p = shape_positions("grid", 100, 1.0)  # 10 × 10 by default
    assert np.allclose(_nearest(p), 1.0) and np.ptp(p[:, 0]) == pytest.approx(9.0)
    np.testing.assert_allclose(p.mean(axis=0), 0.0, atol=1e-12)


def test_circle_chord_and_polygon_perimeter_are_the_spacing() -> None:
    p = shape_positions("circle", 6, 0.8)  # a regular hexagon: radius = side
    np.testing.assert_allclose(np.hypot(*p.T), 0.8, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*(p - np.roll(p, -1, axis=0)).T), 0.8, atol=1e-12)
    q = shape_positions("polygon", 8, 0.5, sides=4)  # a square of side 1 m, two robots per side
    assert len(q) == 8
    side = np.hypot(*(q[0] - q[2]))
    assert side == pytest.approx(1.0)
    np.testing.assert_allclose(np.hypot(*(q - np.roll(q, -1, axis=0)).T), [0.5, 0.5] * 4, atol=1e-12)


def test_line_and_wings() -> None:
    p = shape_positions("line", 4, 0.6)
    np.testing.assert_allclose(p[:, 0], 0.0)
    np.testing.assert_allclose(np.diff(p[:, 1]), -0.6)
    w = shape_positions("v", 5, 1.0, angle_deg=30.0)
    lead = w[0]
    for k, rank, side in ((1, 1, 1), (2, 1, -1), (3, 2, 1), (4, 2, -1)):
        d = w[k] - lead
        assert d[0] == pytest.approx(-rank * math.cos(math.radians(30)))
        assert d[1] == pytest.approx(side * rank * math.sin(math.radians(30)))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: shape_positions("star", 5, 1.0), "unknown shape 'star'"),
        (lambda: shape_positions("polygon", 5, 1.0, sides=2), "at least 3 sides"),
        (lambda: shape_positions("wedge", 5, 1.0, angle_deg=95), "between 0 and 90"),
        (lambda: graph_edges("knn(4)", shape_positions("circle", 4, 1.0)), r"knn\(4\) needs more than 4"),
        (lambda: graph_edges("spanning", shape_positions("circle", 4, 1.0)), "unknown graph rule"),
        (lambda: graph_edges("delaunay", shape_positions("line", 4, 1.0)), "not all on one line"),
        (lambda: graph_edges("rigid", shape_positions("line", 4, 1.0)), "no rigid graph"),
    ],
)
def test_impossible_requests_are_clear_errors(call: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()  # type: ignore[operator]


def test_graph_rules_by_hand_on_a_square() -> None:
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert graph_edges("ring", sq) == [(0, 1), (0, 3), (1, 2), (2, 3)]
    assert graph_edges("complete", sq) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    assert graph_edges("knn(2)", sq) == [(0, 1), (0, 3), (1, 2), (2, 3)]  # the two sides, not the diagonal
    # the 4-cycle flexes (rank 4 < 2·4 − 3); one diagonal makes it rigid
    assert rigidity_rank(sq, graph_edges("ring", sq)) == 4 and not is_rigid(sq, graph_edges("ring", sq))
    assert is_rigid(sq, [(0, 1), (0, 3), (1, 2), (2, 3), (0, 2)])
    rigid = graph_edges("rigid", sq)
    assert len(rigid) == 5 and is_rigid(sq, rigid)


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 30), st.integers(0, 10_000))
def test_rigid_rule_is_minimally_rigid_on_random_positions(n: int, seed: int) -> None:
    p = np.random.default_rng(seed).uniform(-3, 3, (n, 2))
    e = graph_edges("rigid", p)
    assert len(e) == 2 * n - 3 and is_rigid(p, e)  # Laman count, and rigid
    for k in range(len(e)):  # minimal: without any one edge it flexes
        assert not is_rigid(p, e[:k] + e[k + 1 :])
    assert is_rigid(p, graph_edges("delaunay", p))  # a triangulation is rigid


def test_rules_scale_to_256_robots() -> None:
    p = shape_positions("grid", 256, 1.0)
    e = graph_edges("rigid", p)
    assert len(e) == 2 * 256 - 3 and is_rigid(p, e)
    knn = graph_edges("knn(4)", p)
    deg = np.bincount(np.array(knn).ravel(), minlength=256)
    assert deg.min() >= 4 and deg.max() <= 8
