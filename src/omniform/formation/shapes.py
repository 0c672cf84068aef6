"""Formations from a shape and graphs from a rule (scenario keys ``formation.shape`` / ``formation.graph``).

Shapes (desired positions p*_i, metres, centroid at the origin, robot 0 first):

* ``grid``: ``rows`` × ``columns`` robots ``spacing`` apart, row by row (default: as square as
  ``n`` allows, the last row partly filled);
* ``circle``: ``n`` robots evenly on a circle with neighbours ``spacing`` apart (chord length);
* ``polygon``: ``n`` robots on the sides of a regular ``sides``-gon, ``spacing`` apart along its
  perimeter (``sides`` = ``n`` gives the circle's positions);
* ``line``: ``n`` robots on a line across the direction of travel (along y), ``spacing`` apart;
* ``wedge`` / ``v``: a leader at the apex and two wings trailing behind it (−x) at ``angle`` from
  the axis (wedge 60°, v 35° by default), ``spacing`` apart along each wing.

Graph rules (undirected edges [i, j] with i < j):

* ``complete``: all pairs; ``ring``: i – i+1 and n−1 – 0; ``knn(k)``: each robot and its k nearest
  (made symmetric); ``delaunay``: the Delaunay triangulation of the positions (rigid in the plane,
  each robot linked to its geometric neighbours: the scalable choice for large teams);
* ``rigid``: a minimally rigid graph (2N − 3 edges, Laman) built greedily from the shortest links:
  an edge is kept when it raises the rank of the rigidity matrix.

:func:`rigidity_rank` is the rank test (generic infinitesimal rigidity: rank 2N − 3 in the plane).
"""

from __future__ import annotations

import math
import re

import numpy as np

__all__ = ["SHAPES", "graph_edges", "is_rigid", "parse_graph_rule", "rigidity_rank", "shape_positions"]

SHAPES = ("grid", "circle", "polygon", "line", "wedge", "v")
_WING_DEG = {"wedge": 60.0, "v": 35.0}
_KNN = re.compile(r"^knn\(\s*(\d+)\s*\)$")


def shape_positions(
    shape: str,
    n: int,
    spacing: float,
    columns: int | None = None,
    sides: int | None = None,
    angle_deg: float | None = None,
) -> np.ndarray:
    """(n, 2) desired positions (m) of a shape, centred on their mean.

    Raises:
        ValueError: an unknown shape, or parameters the shape cannot take (named in the message).
    """
    if shape == "grid":
        cols = columns if columns is not None else math.ceil(math.sqrt(n))
        if cols < 1:
            raise ValueError(f"columns must be at least 1, got {cols}")
        k = np.arange(n)
        pts = np.column_stack([(k % cols) * spacing, -(k // cols) * spacing]).astype(float)
    elif shape in ("circle", "polygon"):
        pts = _polygon(n, spacing, n if shape == "circle" else sides)
    elif shape == "line":
        pts = np.column_stack([np.zeros(n), -np.arange(n) * spacing])
    elif shape in _WING_DEG:
        pts = _wings(n, spacing, _WING_DEG[shape] if angle_deg is None else angle_deg)
    else:
        raise ValueError(f"unknown shape {shape!r}; one of {', '.join(SHAPES)}")
    return pts - pts.mean(axis=0)


def _polygon(n: int, spacing: float, sides: int | None) -> np.ndarray:
    """n points on a regular polygon, ``spacing`` apart along its perimeter (corners first)."""
    m = n if sides is None else sides
    if m < 3:
        raise ValueError(f"a polygon needs at least 3 sides, got {m}")
    if m == n:  # one robot per corner: chord = spacing
        r = spacing / (2.0 * math.sin(math.pi / n))
        a = 2.0 * math.pi * np.arange(n) / n
        return np.column_stack([r * np.cos(a), r * np.sin(a)])
    perimeter = n * spacing
    side = perimeter / m
    r = side / (2.0 * math.sin(math.pi / m))
    a = 2.0 * math.pi * np.arange(m + 1) / m
    corners = np.column_stack([r * np.cos(a), r * np.sin(a)])
    s = np.arange(n) * spacing  # arc length of each robot along the perimeter
    c = np.minimum((s // side).astype(int), m - 1)
    f = (s - c * side) / side
    return corners[c] + f[:, None] * (corners[c + 1] - corners[c])


def _wings(n: int, spacing: float, angle_deg: float) -> np.ndarray:
    """A leader at the origin, then robots alternately on the left and right wing."""
    if not 0.0 < angle_deg < 90.0:
        raise ValueError(f"angle must be between 0 and 90 degrees, got {angle_deg:g}")
    a = math.radians(angle_deg)
    pts = [(0.0, 0.0)]
    for k in range(1, n):
        rank = (k + 1) // 2
        side = 1.0 if k % 2 else -1.0
        pts.append((-rank * spacing * math.cos(a), side * rank * spacing * math.sin(a)))
    return np.array(pts)


def parse_graph_rule(rule: str) -> tuple[str, int]:
    """``"knn(3)"`` → ``("knn", 3)``; the other rules → ``(rule, 0)``.

    Raises:
        ValueError: an unknown rule.
    """
    text = rule.strip()
    m = _KNN.match(text)
    if m:
        k = int(m.group(1))
        if k < 1:
            raise ValueError(f"knn needs k ≥ 1, got {k}")
        return "knn", k
    if text in ("complete", "ring", "delaunay", "rigid"):
        return text, 0
    raise ValueError(f"unknown graph rule {rule!r}; one of complete, ring, knn(k), delaunay, rigid")


def graph_edges(rule: str, positions: np.ndarray) -> list[tuple[int, int]]:
    """Edges (i < j, sorted) of a graph rule over the desired positions (n, 2).

    Raises:
        ValueError: an unknown rule, knn's k ≥ n, or a Delaunay triangulation of collinear points.
    """
    p = np.asarray(positions, dtype=float)
    n = len(p)
    name, k = parse_graph_rule(rule)
    if name == "complete":
        return [(i, j) for i in range(n) for j in range(i + 1, n)]
    if name == "ring":
        if n < 3:
            return [(0, 1)]
        return sorted({tuple(sorted((i, (i + 1) % n))) for i in range(n)})  # type: ignore[misc]
    if name == "knn":
        if k >= n:
            raise ValueError(f"knn({k}) needs more than {k} robots, the formation has {n}")
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        near = np.argsort(d, axis=1, kind="stable")[:, :k]
        return sorted({(min(i, int(j)), max(i, int(j))) for i in range(n) for j in near[i]})
    if name == "delaunay":
        return _delaunay(p)
    return _minimally_rigid(p)


def _delaunay(p: np.ndarray) -> list[tuple[int, int]]:
    from scipy.spatial import Delaunay, QhullError

    if len(p) < 3:
        return [(0, 1)]
    try:
        tri = Delaunay(p)
    except QhullError as e:
        raise ValueError("delaunay needs positions that are not all on one line (use ring or knn(k))") from e
    edges = set()
    for a, b, c in tri.simplices:
        for i, j in ((a, b), (b, c), (a, c)):
            edges.add((int(min(i, j)), int(max(i, j))))
    return sorted(edges)


def _rigidity_rows(p: np.ndarray, edges: list[tuple[int, int]]) -> np.ndarray:
    """(E, 2N) rigidity matrix: row of edge (i, j) has p_i − p_j at i and p_j − p_i at j."""
    n = len(p)
    r = np.zeros((len(edges), 2 * n))
    for row, (i, j) in enumerate(edges):
        d = p[i] - p[j]
        r[row, 2 * i : 2 * i + 2] = d
        r[row, 2 * j : 2 * j + 2] = -d
    return r


def rigidity_rank(positions: np.ndarray, edges: list[tuple[int, int]] | np.ndarray) -> int:
    """Rank of the rigidity matrix of the framework (graph, positions); 2N − 3 means rigid in the plane."""
    p = np.asarray(positions, dtype=float)
    e = [(int(i), int(j)) for i, j in edges]
    if not e:
        return 0
    r = _rigidity_rows(p, e)
    scale = max(1.0, float(np.abs(r).max()))
    return int(np.linalg.matrix_rank(r / scale, tol=1e-9))


def is_rigid(positions: np.ndarray, edges: list[tuple[int, int]] | np.ndarray) -> bool:
    """Whether the framework is infinitesimally rigid in the plane (rank 2N − 3; N ≤ 2: connected)."""
    n = len(positions)
    if n <= 2:
        return len(list(edges)) >= n - 1
    return rigidity_rank(positions, edges) == 2 * n - 3


def _minimally_rigid(p: np.ndarray) -> list[tuple[int, int]]:
    """Shortest links first; keep an edge when its rigidity row is independent of the kept ones,
    until 2N − 3 (a Laman graph). Candidates are the Delaunay edges (a triangulation is rigid, so it
    holds a minimally rigid subgraph; ≈ 3N of them), then every pair if the points are degenerate.
    The kept rows' span is held as an orthonormal basis, so each trial costs one projection."""
    n = len(p)
    if n <= 2:
        return [(0, 1)]
    target = 2 * n - 3
    try:
        candidates = _delaunay(p)
    except ValueError:
        candidates = []
    every = [(i, j) for i in range(n) for j in range(i + 1, n)]
    scale = max(1.0, float(np.abs(p - p.mean(axis=0)).max()))
    basis = np.zeros((target, 2 * n))
    kept: list[tuple[int, int]] = []
    for pool in (candidates, every):
        for i, j in sorted(pool, key=lambda e: float(np.hypot(*(p[e[0]] - p[e[1]])))):
            row = _rigidity_rows(p / scale, [(i, j)])[0]
            res = row - basis[: len(kept)].T @ (basis[: len(kept)] @ row)
            norm = float(np.linalg.norm(res))
            if norm > 1e-9 * max(1.0, float(np.linalg.norm(row))):
                basis[len(kept)] = res / norm
                kept.append((i, j))
                if len(kept) == target:
                    return sorted(kept)
    raise ValueError("no rigid graph exists for these positions (all robots on one line); use ring or knn(k)")
