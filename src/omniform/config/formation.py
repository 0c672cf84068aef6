"""The formation section of a scenario (``formation``), with formations from a shape and graphs
from a rule (``formation.shape`` / ``.graph``) and starts in formation (``robots.start_centroid``).

::

    formation:
      shape: {type: grid, n: 100, spacing: 1.0}   # or circle, polygon, line, wedge, v
      graph: delaunay                             # or complete, ring, knn(k), rigid
      rigid: true                                 # optional: refuse a graph that is not rigid
    robots:
      start_centroid: [0, 0]                      # instead of listing start: the formation there

The shape and the rule are expanded into ``formation.positions`` and ``formation.edges`` before
the formation is validated, so every check of an explicit formation (distinct positions, a
connected graph, the spacing against the robots' size) holds for them too. Giving both a shape
and positions (as a scenario written back out does) is allowed when they agree.
The geometry is :mod:`omniform.formation.shapes`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    Strict,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from omniform.formation.graph import laplacian
from omniform.formation.shapes import graph_edges, is_rigid, parse_graph_rule, rigidity_rank, shape_positions

from .common import Bool, Int, Num, Point, Problem, StrictModel, fmt_point, problem, problems, short_repr
from .limits import MAX_ROBOTS

__all__ = [
    "FormationConfig",
    "GraphRule",
    "ShapeConfig",
    "connected_components",
    "expand_formation",
    "start_from_centroid",
]


def _rule(v: str) -> str:
    parse_graph_rule(v)  # ValueError → pydantic's message with the rule named
    return v


#: A graph rule: ``complete``, ``ring``, ``knn(k)``, ``delaunay`` or ``rigid``.
GraphRule = Annotated[str, Strict(), AfterValidator(_rule)]


class ShapeConfig(StrictModel):
    """A formation from a shape (scenario key ``formation.shape``); positions centred on their mean."""

    type: Literal["grid", "circle", "polygon", "line", "wedge", "v"] = Field(
        description="grid | circle | polygon | line (across the direction of travel) | wedge | v. Required."
    )
    n: Int = Field(ge=2, le=MAX_ROBOTS, description="Number of robots, 2..1000. Required.")
    spacing: Num = Field(gt=0, description="Distance between neighbouring robots (m). Required.")
    columns: Int | None = Field(
        default=None, ge=1, description="grid: robots per row; default the square root of n, rounded up."
    )
    sides: Int | None = Field(
        default=None, ge=3, description="polygon: number of sides; default n (one robot per corner)."
    )
    angle: Num | None = Field(
        default=None,
        gt=0,
        lt=90,
        description="wedge / v: angle of each wing from the direction of travel (deg); default 60 / 35.",
    )

    def positions(self) -> np.ndarray:
        """(n, 2) desired positions (m)."""
        return shape_positions(self.type, self.n, float(self.spacing), self.columns, self.sides, self.angle)


def _validation_problems(err: ValidationError, prefix: str) -> list[Problem]:
    out: list[Problem] = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"])
        out.append((f"{prefix}.{loc}" if loc else prefix, str(e["msg"])))
    return out


def _same(a: Any, b: np.ndarray) -> bool:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return False
    return arr.shape == b.shape and bool(np.allclose(arr, b, rtol=0, atol=1e-9))


def expand_formation(data: Any) -> Any:
    """The raw ``formation`` mapping with ``shape`` expanded into ``positions`` and ``graph`` into
    ``edges`` (both left in place). Problems are raised with their paths under ``formation``."""
    if not isinstance(data, dict) or ("shape" not in data and "graph" not in data):
        return data
    out = dict(data)
    if out.get("shape") is not None:
        try:
            shape = ShapeConfig.model_validate(out["shape"])
        except ValidationError as err:
            raise problems(_validation_problems(err, "shape")) from None
        pts = shape.positions()
        if "positions" in out and not _same(out["positions"], pts):
            msg = "given together with shape, and not the shape's positions: give one"
            raise problems([("positions", msg)])
        out["positions"] = pts.tolist()
    rule = out.get("graph")
    if isinstance(rule, str) and "positions" in out:
        try:
            pts = np.asarray(out["positions"], dtype=float).reshape(-1, 2)
        except (TypeError, ValueError):
            return out  # the positions' own errors are reported by their field
        if not np.isfinite(pts).all():
            return out
        try:
            edges = graph_edges(rule, pts)
        except ValueError as err:
            raise problems([("graph", str(err))]) from None
        if "edges" in out and out["edges"] is not None and not _same(out["edges"], np.asarray(edges, float)):
            raise problems([("edges", "given together with graph, and not the rule's edges: give one")])
        out["edges"] = [list(e) for e in edges]
    return out


def start_from_centroid(data: Any) -> Any:
    """The raw scenario mapping with ``robots.start`` filled from ``robots.start_centroid``: the
    expanded formation's desired positions, shifted so their mean is at that point. A ``start``
    given as well must be that one (a scenario written back out holds both)."""
    if not isinstance(data, dict):
        return data
    robots, formation = data.get("robots"), data.get("formation")
    if not isinstance(robots, dict) or robots.get("start_centroid") is None:
        return data
    c = robots["start_centroid"]
    if not (isinstance(c, (list, tuple)) and len(c) == 2 and all(_finite(v) for v in c)):
        return data  # the field reports it
    try:
        f = expand_formation(formation)
    except PydanticCustomError as err:
        inner = (err.context or {}).get("problems", [])
        raise problems([(f"formation.{p}", m) for p, m in inner]) from None
    if not isinstance(f, dict) or "positions" not in f:
        raise problems([("robots.start_centroid", "needs formation.positions or formation.shape")])
    try:
        pts = np.asarray(f["positions"], dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        return data  # formation.positions reports its own error
    start = pts - pts.mean(axis=0) + np.asarray(c, dtype=float)
    if "start" in robots and not _same(robots["start"], start):
        msg = "given together with start_centroid, and not the formation placed there: give one"
        raise problems([("robots.start", msg)])
    return {**data, "robots": {**robots, "start": start.tolist()}, "formation": f}


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _positive_finite(v: float) -> bool:
    """Whether a number is a finite float > 0 (an integer too large for a float is not)."""
    try:
        f = float(v)
    except OverflowError:
        return False
    return math.isfinite(f) and f > 0


def _weights_before(value: Any) -> Any:
    """Validate ``formation.weights``: one positive number, or a list of positive numbers."""
    if _is_number(value):
        if not _positive_finite(value):
            raise problem("", f"must be a finite number > 0 (got {short_repr(value)})")
        return float(value)
    if isinstance(value, (list, tuple)):
        bad: list[Problem] = []
        for k, w in enumerate(value):
            if not _is_number(w):
                bad.append((f"[{k}]", f"expected a number, got {short_repr(w)}"))
            elif not _positive_finite(w):
                bad.append((f"[{k}]", f"must be a finite number > 0 (got {short_repr(w)})"))
        if bad:
            raise problems(bad)
        return [float(w) for w in value]
    raise problem("", f"expected a number > 0 or a list of one per edge, got {short_repr(value)}")


def _edge_before(value: Any) -> Any:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise PydanticCustomError(
            "edge_type", "expected an edge [i, j] of two robot indices, got {got}", {"got": short_repr(value)}
        )
    return tuple(value)


#: An undirected edge ``[i, j]`` between robots i and j.
Edge = Annotated[tuple[Int, Int], BeforeValidator(_edge_before)]


def connected_components(n: int, edges: Sequence[tuple[int, int]]) -> list[list[int]]:
    """Connected components of an undirected graph on nodes ``0..n-1``, each sorted, by smallest node."""
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in edges:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


class FormationConfig(StrictModel):
    """Desired formation and communication graph (scenario key ``formation``)."""

    positions: list[Point] = Field(
        min_length=2,
        max_length=MAX_ROBOTS,
        description="Desired positions p*_i [[x, y], ...] (m), one per robot, any common origin. Required.",
    )
    edges: list[Edge] | None = Field(
        default=None,
        description="Undirected graph edges [[i, j], ...]; default null = complete graph "
        "(all pairs i < j in lexicographic order). Must be connected.",
    )
    weights: Annotated[float | list[float], BeforeValidator(_weights_before)] = Field(
        default=1.0,
        description="Edge weights w_ij > 0 (dimensionless): one number for all edges, or a list "
        "with one per edge (in `edges` order); default 1.",
    )
    shape: ShapeConfig | None = Field(
        default=None,
        description="The positions from a shape instead of a list: {type: grid | circle | polygon | "
        "line | wedge | v, n, spacing (m), columns, sides, angle (deg)}; default null.",
    )
    graph: GraphRule | None = Field(
        default=None,
        description="The edges from a rule instead of a list: complete | ring | knn(k) | delaunay | "
        "rigid (minimally rigid, 2N - 3 edges); default null.",
    )
    rigid: Bool = Field(
        default=False,
        description="Refuse a graph that is not rigid in the plane (rigidity-matrix rank 2N - 3 at the "
        "desired positions); default false.",
    )

    @model_validator(mode="before")
    @classmethod
    def _from_shape_and_rule(cls, data: Any) -> Any:
        return expand_formation(data)

    @property
    def n(self) -> int:
        """Number of robots (length of ``positions``)."""
        return len(self.positions)

    @model_validator(mode="after")
    def _check_graph(self) -> FormationConfig:
        found: list[Problem] = []
        n = self.n
        seen_pos: dict[tuple[float, float], int] = {}
        for i, p in enumerate(self.positions):
            if p in seen_pos:
                found.append(
                    (f"positions[{i}]", f"same desired position as positions[{seen_pos[p]}] {fmt_point(p)}")
                )
            else:
                seen_pos[p] = i
        edges_ok = True
        if self.edges is not None:
            seen: dict[frozenset[int], int] = {}
            for k, (i, j) in enumerate(self.edges):
                missing = [r for r in (i, j) if not 0 <= r < n]
                if missing:
                    found.extend(
                        (f"edges[{k}]", f"robot {r} does not exist (robots are 0..{n - 1})") for r in missing
                    )
                    edges_ok = False
                elif i == j:
                    found.append((f"edges[{k}]", f"self edge [{i}, {j}]"))
                    edges_ok = False
                elif frozenset((i, j)) in seen:
                    found.append((f"edges[{k}]", f"duplicate of edges[{seen[frozenset((i, j))]}] [{i}, {j}]"))
                    edges_ok = False
                else:
                    seen[frozenset((i, j))] = k
        n_edges = len(self.edges) if self.edges is not None else n * (n - 1) // 2
        if isinstance(self.weights, list) and len(self.weights) != n_edges:
            found.append(("weights", f"has {len(self.weights)} weights but there are {n_edges} edges"))
        if edges_ok and self.edges is not None:
            comps = connected_components(n, self.edges)
            if len(comps) > 1:
                text = " and ".join("{" + ", ".join(map(str, c)) + "}" for c in comps)
                found.append(("edges", f"graph is not connected: components {text}"))
        if not found and self.rigid and not is_rigid(self.position_array(), self.edge_list()):
            rank = rigidity_rank(self.position_array(), self.edge_list())
            found.append(
                ("edges", f"graph is not rigid at the desired positions: rigidity-matrix rank {rank}, "
                 f"a rigid graph of {n} robots has {2 * n - 3} (graph: rigid or delaunay builds one)")
            )  # fmt: skip
        if found:
            raise problems(found)
        return self

    def edge_list(self) -> list[tuple[int, int]]:
        """Edges as ``(i, j)`` pairs (the complete graph when ``edges`` is null)."""
        if self.edges is None:
            return list(combinations(range(self.n), 2))
        return [(int(i), int(j)) for i, j in self.edges]

    def edge_array(self) -> np.ndarray:
        """Edges as an ``(E, 2)`` int array."""
        return np.asarray(self.edge_list(), dtype=int).reshape(-1, 2)

    def weight_array(self) -> np.ndarray:
        """Edge weights as an ``(E,)`` float array (aligned with :meth:`edge_array`)."""
        if isinstance(self.weights, list):
            return np.asarray(self.weights, dtype=float)
        return np.full(len(self.edge_list()), float(self.weights))

    def position_array(self) -> np.ndarray:
        """Desired positions as an ``(N, 2)`` float array."""
        return np.asarray(self.positions, dtype=float).reshape(-1, 2)

    def laplacian(self) -> np.ndarray:
        """Weighted graph Laplacian ``L = D - W`` as an ``(N, N)`` float array."""
        return laplacian(self.n, self.edge_array(), self.weight_array())
