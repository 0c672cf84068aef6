"""The compiled 2-D QP of the safety filter against quadprog on random problems."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, example, given, settings
from hypothesis import strategies as st
from tests.control.safety_reference import reference_qp, safety_params, verdict

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import ROW_SIZE
from omniform.control.safety.qp import (
    clip,
    inside,
    inside_regular,
    keeps_regular,
    nearest_on_boundary,
    nearest_on_regular,
    regular_polygon,
    satisfies,
    solve,
)

PRM = safety_params(polygon_sides=16)
K = int(PRM[S.SIDES])

coord = st.floats(-2.0, 2.0, allow_nan=False)
halfplane = st.tuples(st.floats(0.0, 2 * math.pi), st.floats(-1.0, 1.0))


def _kgon_halfplanes(cx: float, cy: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    phi = 2 * np.pi * np.arange(K) / K
    g = np.column_stack([np.cos(phi), np.sin(phi)])
    return g, radius * math.cos(math.pi / K) + g @ np.array([cx, cy])


@settings(max_examples=200, deadline=None)
@given(
    ux=coord,
    uy=coord,
    cx=st.floats(-0.5, 0.5),
    cy=st.floats(-0.5, 0.5),
    radius=st.floats(0.05, 1.0),
    planes=st.lists(halfplane, max_size=10),
)
def test_solver_agrees_with_quadprog(
    ux: float, uy: float, cx: float, cy: float, radius: float, planes: list[tuple[float, float]]
) -> None:
    rows = np.zeros((max(len(planes), 1), ROW_SIZE))
    for k, (theta, beta) in enumerate(planes):
        rows[k, :3] = (math.cos(theta), math.sin(theta), beta)
        rows[k, 6] = 1.0
    g0, h0 = _kgon_halfplanes(cx, cy, radius)
    g = np.vstack([g0, rows[: len(planes), :2]])
    h = np.concatenate([h0, rows[: len(planes), 2]])
    feasible = verdict(g, h)
    assume(feasible is not None)
    poly = np.zeros((2, K + len(planes) + 1, 2))
    m = regular_polygon(poly[0], cx, cy, radius, PRM)
    x, y, ok = solve(ux, uy, rows, len(planes), poly, m)
    ref = reference_qp(np.array([ux, uy]), g, h)
    event("infeasible" if not feasible else "u_nom kept" if (x, y) == (ux, uy) else "projected")
    assert ok == feasible
    assert (ref is not None) == feasible
    if ok:
        assert ref is not None
        assert x == pytest.approx(ref[0], abs=1e-6)
        assert y == pytest.approx(ref[1], abs=1e-6)


def test_clip_square_by_a_diagonal():
    src = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    dst = np.zeros((5, 2))
    # x + y ≤ 1 keeps the lower-left triangle; the corner (1, 1) goes, (1, 0) and (0, 1) stay on the line
    m = clip(src, 4, 1.0, 1.0, 1.0, dst)
    assert m == 3
    assert dst[:3].tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    # x ≤ 0.5 cuts two edges
    m = clip(src, 4, 1.0, 0.0, 0.5, dst)
    assert m == 4
    assert dst[:4].tolist() == [[0.0, 0.0], [0.5, 0.0], [0.5, 1.0], [0.0, 1.0]]
    assert clip(src, 4, 1.0, 0.0, -0.1, dst) == 0


def test_nearest_point_is_an_edge_projection_or_a_vertex():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert nearest_on_boundary(0.5, -2.0, square, 4) == (0.5, 0.0)  # one active constraint
    assert nearest_on_boundary(3.0, 2.0, square, 4) == (1.0, 1.0)  # two: the vertex
    # a polygon clipped down to one point
    assert nearest_on_boundary(3.0, 2.0, square, 1) == (0.0, 0.0)


def test_regular_polygon_vertices_lie_on_its_edges():
    poly = np.zeros((K, 2))
    m = regular_polygon(poly, 0.3, -0.2, 0.5, PRM)
    g, h = _kgon_halfplanes(0.3, -0.2, 0.5)
    assert m == K
    slack = g @ poly.T - h[:, None]  # (edge, vertex)
    assert slack.max() < 1e-12
    # each vertex is on exactly two edges: j and j + 1
    on = np.abs(slack) < 1e-12
    assert on.sum(axis=0).tolist() == [2] * K
    assert np.allclose(np.hypot(poly[:, 0] - 0.3, poly[:, 1] + 0.2), 0.5)


@settings(max_examples=300, deadline=None)
@given(
    ux=st.floats(-3.0, 3.0),
    uy=st.floats(-3.0, 3.0),
    px=st.floats(-0.8, 0.8),
    py=st.floats(-0.8, 0.8),
    planes=st.lists(st.tuples(st.floats(0.0, 2 * math.pi), st.floats(-0.5, 1.0)), max_size=6),
)
# found by hypothesis in a CI run: the optimum (0, y) lies on the K-gon's flat top edge, which the
# plane x <= 1e-9 cuts 1e-9 beside it; the solver answered that vertex (its distance to u differs
# by 5e-19 m²), the shortcut the exact foot of the perpendicular
@example(ux=0.0, uy=1.0, px=0.0, py=0.0, planes=[(0.0, 1e-09)])
def test_the_filters_one_polygon_shortcut_gives_the_solvers_answer(
    ux: float, uy: float, px: float, py: float, planes: list[tuple[float, float]]
) -> None:
    """Where the filter takes its O(K) shortcut (u projected onto the acceleration or the speed
    K-gon alone), the answer is the full clipping solver's (itself checked against quadprog above)."""
    from omniform.control.safety.filter import _projected, limit_rows

    nb = len(planes)
    rows = np.zeros((nb + 2 * K, ROW_SIZE))
    for k, (theta, beta) in enumerate(planes):
        rows[k, :3] = (math.cos(theta), math.sin(theta), beta)
        rows[k, 6] = 1.0
    x, y, ok = _projected(ux, uy, px, py, rows, nb, PRM)
    event("shortcut" if ok else "solver")
    n = limit_rows(rows, nb, px, py, PRM)
    poly = np.zeros((2, n + 1, 2))
    if ok:
        m = regular_polygon(poly[0], px, py, PRM[S.A_MAX] * PRM[S.PERIOD], PRM)
        sx, sy, feasible = solve(ux, uy, rows, n, poly, m)
        assert feasible
        # the same minimiser: equal distances to u (the objective is strictly convex, its minimiser
        # unique), the shortcut's point within every row, and the points within the solver's
        # clipping tolerance of each other (a vertex within 1e-9 of the optimum may be its answer)
        d_short = (x - ux) ** 2 + (y - uy) ** 2
        d_solver = (sx - ux) ** 2 + (sy - uy) ** 2
        assert d_short == pytest.approx(d_solver, rel=1e-12, abs=1e-15)
        assert d_short <= d_solver + 1e-15
        used = rows[:n, 6] > 0.5
        assert np.all((rows[:n, 0] * x + rows[:n, 1] * y <= rows[:n, 2] + 1e-9) | ~used)
        assert x == pytest.approx(sx, abs=1e-8)
        assert y == pytest.approx(sy, abs=1e-8)


@pytest.mark.parametrize("sides", [8, 13, 24, 64])
def test_the_regular_polygon_forms_answer_as_the_loops_bit_for_bit(sides: int) -> None:
    """``inside_regular``, ``keeps_regular`` and ``nearest_on_regular`` read 3 edges of a regular
    K-gon instead of all K: on random points (many within 1e-13 of an edge line or at a vertex)
    they give the loops' answers (``inside``, ``satisfies`` over the K half-planes as
    ``filter.limit_rows`` writes them, ``nearest_on_boundary`` on the built polygon) to the bit."""
    prm = safety_params(polygon_sides=sides)
    rng = np.random.default_rng(sides)
    phi = 2 * np.pi * np.arange(sides) / sides
    inner = math.cos(math.pi / sides)
    poly = np.zeros((sides, 2))
    rows = np.zeros((sides, ROW_SIZE))
    rows[:, 0], rows[:, 1] = np.cos(phi), np.sin(phi)
    outside = 0
    for trial in range(4000):
        cx, cy = (0.0, 0.0) if trial % 5 == 0 else rng.normal(0.0, 0.5, 2)
        radius = 10 ** rng.uniform(-3, 0.3)
        regular_polygon(poly, cx, cy, radius, prm)
        beta0 = radius * inner
        for j in range(sides):  # limit_rows' arithmetic
            rows[j, 2] = beta0 + rows[j, 0] * cx + rows[j, 1] * cy
        j = rng.integers(sides)
        kind = trial % 4
        if kind == 0:  # anywhere
            ang, rr = rng.uniform(-4, 4), radius * rng.uniform(0, 2)
        elif kind == 1:  # next to a vertex direction
            ang = phi[j] + math.pi / sides + rng.normal(0, 1e-9)
            rr = radius * (1 + 10 ** rng.uniform(-15, -1))
        else:  # within 1e-13 (relative) of an edge line
            ang = phi[j] + rng.uniform(-math.pi / sides, math.pi / sides)
            rr = beta0 / math.cos(ang - phi[j]) * (1 + rng.normal(0, 1e-13))
        x, y = (poly[j, 0], poly[j, 1]) if kind == 3 else (cx + rr * math.cos(ang), cy + rr * math.sin(ang))
        assert inside_regular(cx, cy, radius, prm, x, y) == inside(poly, sides, x, y)
        for tol in (0.0, 1e-12):
            assert keeps_regular(cx, cy, beta0, prm, x, y, tol) == satisfies(rows, sides, x, y, tol)
        if not inside(poly, sides, x, y):
            outside += 1
            assert nearest_on_regular(cx, cy, radius, prm, x, y) == nearest_on_boundary(x, y, poly, sides)
    assert outside > 1000
