"""Formations from a shape and graphs from a rule, in scenario files (``formation.shape`` / ``.graph``).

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

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, Field, Strict, ValidationError
from pydantic_core import PydanticCustomError

from omniform.formation.shapes import graph_edges, parse_graph_rule, shape_positions

from .common import MODEL_CONFIG, Int, Num, Problem, problems
from .limits import MAX_ROBOTS

__all__ = ["GraphRule", "ShapeConfig", "expand_formation", "start_from_centroid"]


def _rule(v: str) -> str:
    parse_graph_rule(v)  # ValueError → pydantic's message with the rule named
    return v


#: A graph rule: ``complete``, ``ring``, ``knn(k)``, ``delaunay`` or ``rigid``.
GraphRule = Annotated[str, Strict(), AfterValidator(_rule)]


class ShapeConfig(BaseModel):
    """A formation from a shape (scenario key ``formation.shape``); positions centred on their mean."""

    model_config = MODEL_CONFIG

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
