"""Obstacle and world models (scenario key ``world``).

Each item of ``world.obstacles`` has exactly one shape key::

    - circle: {center: [4, 7], radius: 0.75}
    - polygon: [[6, 0], [7, 0], [7, 1], [6, 1]]          # convex, any orientation
    - segment: {from: [0, -3], to: [10, -3]}            # a wall (zero thickness)

plus an optional ``motion``: ``{velocity: [vx, vy]}`` (constant velocity, m/s) or
``{waypoints: [[x, y], ...], speed: 0.3, loop: false}``. The shape as written is the obstacle at
t = 0. With waypoints, the obstacle translates (without rotating) so that its reference point
(:attr:`ObstacleConfig.reference_point`: circle centre, polygon vertex mean, segment midpoint)
visits the waypoints in order at ``speed``; with ``loop`` it then returns to its initial position
and repeats, otherwise it stops at the last waypoint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

from omniform.core import registry

from .common import Bool, DropNoneModel, Num, Point, StrictModel, fmt_point, problem, problems
from .random_obstacles import RandomObstaclesConfig


class CircleShape(StrictModel):
    """A disc obstacle."""

    center: Point = Field(description="Centre [x, y] at t = 0 (m). Required.")
    radius: Num = Field(gt=0, description="Radius (m), > 0. Required.")


class SegmentShape(BaseModel):
    """A wall: the straight segment between two distinct points (zero thickness).

    In YAML the keys are ``from`` and ``to``; in Python the first is the attribute ``from_``
    (build one with ``SegmentShape.between(a, b)`` or ``SegmentShape.model_validate({...})``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, serialize_by_alias=True)

    from_: Point = Field(alias="from", description="First end point [x, y] (m). Required.")
    to: Point = Field(description="Second end point [x, y] (m), distinct from `from`. Required.")

    @classmethod
    def between(cls, a: Sequence[float], b: Sequence[float]) -> SegmentShape:
        """Segment from ``a`` to ``b``."""
        return cls.model_validate({"from": a, "to": b})

    @model_validator(mode="after")
    def _distinct(self) -> SegmentShape:
        if self.from_ == self.to:
            raise problem("to", f"segment end points are identical {fmt_point(self.to)}")
        return self


class MotionConfig(StrictModel):
    """Motion of an obstacle: either constant ``velocity`` or ``waypoints`` + ``speed`` (+ ``loop``)."""

    velocity: Point | None = Field(
        default=None, description="Constant velocity [vx, vy] (m/s). Default: none."
    )
    waypoints: list[Point] | None = Field(
        default=None,
        description="Positions of the reference point to visit in order (m), at least one. Default: none.",
    )
    speed: Num | None = Field(
        default=None,
        gt=0,
        description="Travel speed along the waypoints (m/s), > 0; required with waypoints.",
    )
    loop: Bool = Field(
        default=False,
        description="With waypoints: return to the start and repeat (default false = stop at the last).",
    )

    @model_validator(mode="after")
    def _one_kind(self) -> MotionConfig:
        if (self.velocity is None) == (self.waypoints is None):
            raise problem("", "give exactly one of 'velocity' or 'waypoints'")
        if self.velocity is not None:
            if self.speed is not None:
                raise problem("speed", "only used with 'waypoints' (the speed of 'velocity' is its norm)")
            if self.loop:
                raise problem("loop", "only used with 'waypoints'")
        else:
            assert self.waypoints is not None
            if not self.waypoints:
                raise problem("waypoints", "needs at least one point")
            if self.speed is None:
                raise problem("speed", "required with 'waypoints' (m/s, > 0)")
        return self

    @property
    def kind(self) -> Literal["velocity", "waypoints"]:
        """``'velocity'`` or ``'waypoints'``."""
        return "velocity" if self.velocity is not None else "waypoints"

    @model_serializer(mode="wrap")
    def _drop_unset(self, handler: Any) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            data = {k: v for k, v in data.items() if v is not None}
            if self.velocity is not None:
                data.pop("loop", None)
        return data


def _polygon_problem(vertices: Sequence[Sequence[float]]) -> str | None:
    """Why ``vertices`` is not a convex, non-degenerate polygon (``None`` if it is one)."""
    n = len(vertices)
    if n < 3:
        return f"a polygon needs at least 3 vertices, got {n}"
    scale = max(max(abs(v[0]), abs(v[1])) for v in vertices) or 1.0
    eps = 1e-12 * scale * scale
    for k in range(n):
        a, b = vertices[k], vertices[(k + 1) % n]
        if a[0] == b[0] and a[1] == b[1]:
            return f"vertices {k} and {(k + 1) % n} are identical {fmt_point(a)}"
    area2 = 0.0
    sign = 0
    turning = 0.0
    for k in range(n):
        a, b, c = vertices[k - 1], vertices[k], vertices[(k + 1) % n]
        e1 = (b[0] - a[0], b[1] - a[1])
        e2 = (c[0] - b[0], c[1] - b[1])
        cross = e1[0] * e2[1] - e1[1] * e2[0]
        dot = e1[0] * e2[0] + e1[1] * e2[1]
        turning += math.atan2(cross, dot)
        area2 += a[0] * b[1] - b[0] * a[1]
        if abs(cross) <= eps:
            if dot < 0:
                return f"polygon folds back on itself at vertex {k}"
            continue
        s = 1 if cross > 0 else -1
        if sign == 0:
            sign = s
        elif s != sign:
            return f"polygon is not convex (at vertex {k})"
    if abs(area2) <= eps:
        return "polygon has zero area"
    if abs(abs(turning) - 2 * math.pi) > 1e-6:
        return "polygon is self-intersecting (not convex)"
    return None


def _segment_distance(p: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """Distance from point ``p`` to segment ``a``-``b``."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    den = dx * dx + dy * dy
    t = 0.0 if den == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / den))
    return math.hypot(p[0] - (a[0] + t * dx), p[1] - (a[1] + t * dy))


class ObstacleConfig(DropNoneModel):
    """One obstacle: exactly one of ``circle``, ``polygon``, ``segment``; optional ``motion``."""

    circle: CircleShape | None = Field(default=None, description="A disc (see CircleShape).")
    polygon: list[Point] | None = Field(
        default=None,
        description="Vertices [[x, y], ...] (m) of a convex polygon, at least 3, any orientation; "
        "stored as given.",
    )
    segment: SegmentShape | None = Field(default=None, description="A wall (see SegmentShape).")
    motion: MotionConfig | None = Field(default=None, description="Motion; default none (static).")

    @field_validator("polygon")
    @classmethod
    def _convex(cls, value: list[tuple[float, float]] | None) -> list[tuple[float, float]] | None:
        if value is not None:
            why = _polygon_problem(value)
            if why is not None:
                raise problem("", why)
        return value

    @model_validator(mode="after")
    def _one_shape(self) -> ObstacleConfig:
        given = [k for k in ("circle", "polygon", "segment") if getattr(self, k) is not None]
        if len(given) != 1:
            got = ", ".join(given) if given else "none"
            raise problem("", f"give exactly one shape key of 'circle', 'polygon', 'segment' (got {got})")
        return self

    @property
    def kind(self) -> Literal["circle", "polygon", "segment"]:
        """The shape key: ``'circle'``, ``'polygon'`` or ``'segment'``."""
        if self.circle is not None:
            return "circle"
        if self.polygon is not None:
            return "polygon"
        return "segment"

    @property
    def is_moving(self) -> bool:
        """Whether the obstacle has a ``motion``."""
        return self.motion is not None

    @property
    def reference_point(self) -> tuple[float, float]:
        """Point that follows ``motion.waypoints``: circle centre, polygon vertex mean, segment midpoint."""
        if self.circle is not None:
            return self.circle.center
        if self.polygon is not None:
            n = len(self.polygon)
            return (sum(v[0] for v in self.polygon) / n, sum(v[1] for v in self.polygon) / n)
        assert self.segment is not None
        a, b = self.segment.from_, self.segment.to
        return ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)

    def signed_distance(self, p: Sequence[float]) -> float:
        """Distance (m) from point ``p`` to the shape at t = 0; negative inside a circle or polygon."""
        if self.circle is not None:
            c = self.circle.center
            return math.hypot(p[0] - c[0], p[1] - c[1]) - self.circle.radius
        if self.segment is not None:
            return _segment_distance(p, self.segment.from_, self.segment.to)
        assert self.polygon is not None
        poly = self.polygon
        n = len(poly)
        d = min(_segment_distance(p, poly[k], poly[(k + 1) % n]) for k in range(n))
        crosses = [
            (poly[(k + 1) % n][0] - poly[k][0]) * (p[1] - poly[k][1])
            - (poly[(k + 1) % n][1] - poly[k][1]) * (p[0] - poly[k][0])
            for k in range(n)
        ]
        inside = all(c >= 0 for c in crosses) or all(c <= 0 for c in crosses)
        return -d if inside else d


class WorldConfig(StrictModel):
    """The world: a list of obstacles (scenario key ``world``), optionally plus a random field.

    With ``random_obstacles`` the validated scenario's ``obstacles`` holds the explicit obstacles
    followed by the generated circles (see ``random_obstacles.py``); dumping drops the generated
    ones again, since the ``random_obstacles`` key reproduces them.
    """

    obstacles: list[ObstacleConfig] = Field(
        default_factory=list, description="Obstacles (see ObstacleConfig). Default: none."
    )
    random_obstacles: RandomObstaclesConfig | None = Field(
        default=None,
        description="A seeded random field of circles (see RandomObstaclesConfig). Default: none.",
    )
    _generated: int = PrivateAttr(default=0)

    @model_validator(mode="before")
    @classmethod
    def _lower_registered_shapes(cls, data: Any) -> Any:
        """Replace every obstacle given by a registered shape key (``core.registry.register_shape``)
        by the primitive obstacles it lowers to, each with the item's ``motion``."""
        if not isinstance(data, dict) or not isinstance(data.get("obstacles"), list):
            return data
        shapes = registry.names("shape")
        if not shapes:
            return data
        out: list[Any] = []
        found: list[tuple[str, str]] = []
        for k, item in enumerate(data["obstacles"]):
            key = next((s for s in shapes if isinstance(item, dict) and s in item), None)
            if key is None:
                out.append(item)
                continue
            extra = sorted(set(item) - {key, "motion"})
            if extra:
                msg = f"a {key} obstacle takes only {key!r} and 'motion', not {extra}"
                found.append((f"obstacles[{k}]", msg))
                continue
            model: Any = registry.resolve(registry.entry("shape", key).batch)  # type: ignore[arg-type]
            try:
                prims = model.model_validate(item[key]).lower()
            except ValidationError as err:
                for e in err.errors():
                    loc = ".".join(str(x) for x in e["loc"])
                    found.append((f"obstacles[{k}].{key}" + (f".{loc}" if loc else ""), e["msg"]))
                continue
            out.extend({**prim, **({"motion": item["motion"]} if "motion" in item else {})} for prim in prims)
        if found:
            raise problems(found)
        return {**data, "obstacles": out}

    @property
    def generated_count(self) -> int:
        """How many of ``obstacles`` (the last ones) were generated from ``random_obstacles``."""
        return self._generated

    def with_generated(self, circles: Sequence[tuple[tuple[float, float], float]]) -> WorldConfig:
        """A copy with ``circles`` ``((x, y), r)`` appended as generated obstacles."""
        extra = [ObstacleConfig(circle=CircleShape(center=c, radius=r)) for c, r in circles]
        world = self.model_copy(update={"obstacles": [*self.obstacles, *extra]})
        world._generated = self._generated + len(extra)
        return world

    @model_serializer(mode="wrap")
    def _drop_generated(self, handler: Any) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            if self._generated:
                data["obstacles"] = data["obstacles"][: len(self.obstacles) - self._generated]
            if data.get("random_obstacles") is None:
                data.pop("random_obstacles", None)
        return data
