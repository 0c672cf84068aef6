"""A seeded random obstacle field (scenario key ``world.random_obstacles``).

::

    world:
      random_obstacles:
        count: 25                  # circles to place
        radius: [0.2, 0.4]         # one radius, or [min, max] drawn uniformly (m)
        area: [[2, -4], [14, 4]]   # [[x_min, y_min], [x_max, y_max]] the centres are drawn in (m)
        seed: 3                    # the field is the same for every episode and every run
        min_gap: 1.0               # free space between two circles' surfaces, at least (m)
        clear_of_start_and_goal: 1.0   # free space around every start body and goal point (m)

The circles are drawn one after the other (centre uniform in ``area``, radius uniform in the
range) and a draw that violates ``min_gap`` or the start/goal clearance is redrawn, up to
``max_attempts`` draws in all; if fewer than ``count`` circles fit, the scenario is invalid (with
how many fitted). A field whose circles cannot fit by area alone is refused before any draw. The
generated circles follow the explicit ``world.obstacles`` in obstacle order;
a dumped scenario keeps only the ``random_obstacles`` key, so it loads back to the same field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from .common import Int, Num, Point, StrictModel, fmt_num, problem, short_repr
from .limits import MAX_RANDOM_ATTEMPTS, MAX_RANDOM_COUNT, MAX_SEED


def _radius_before(value: Any) -> Any:
    """``radius``: one number > 0, or ``[min, max]`` with 0 < min <= max."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (value, value)
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return tuple(value)
    raise problem("", f"expected a radius > 0 or a range [min, max], got {short_repr(value)}")


class RandomObstaclesConfig(StrictModel):
    """A seeded field of random circles (``world.random_obstacles``)."""

    count: Int = Field(
        ge=1, le=MAX_RANDOM_COUNT, description="Number of circles to place, 1..10000. Required."
    )
    radius: Annotated[tuple[Num, Num], BeforeValidator(_radius_before)] = Field(
        description="Circle radius (m): one number, or [min, max] drawn uniformly. Required."
    )
    area: tuple[Point, Point] = Field(
        description="[[x_min, y_min], [x_max, y_max]] the centres are drawn in (m). Required."
    )
    seed: Int = Field(
        default=0, ge=0, le=MAX_SEED, description="Seed of the field (the same in every episode); default 0."
    )
    min_gap: Num = Field(
        default=0.0, ge=0, description="Least free space between two circles' surfaces (m); default 0."
    )
    clear_of_start_and_goal: Num = Field(
        default=1.0,
        ge=0,
        description="Least free space between a circle and every robot's start body and every goal "
        "point or waypoint (m); default 1.",
    )
    max_attempts: Int = Field(
        default=100000,
        ge=1,
        le=MAX_RANDOM_ATTEMPTS,
        description="Draws allowed in all before giving up, 1..10^6; default 100000.",
    )

    @model_validator(mode="after")
    def _ordered(self) -> RandomObstaclesConfig:
        lo, hi = self.radius
        if lo <= 0:
            raise problem("radius", f"must be > 0 (got {fmt_num(lo)})")
        if hi < lo:
            raise problem(
                "radius", f"range [min, max] must have min <= max (got [{fmt_num(lo)}, {fmt_num(hi)}])"
            )
        (x0, y0), (x1, y1) = self.area
        if not (x1 > x0 and y1 > y0):
            raise problem(
                "area", "must be [[x_min, y_min], [x_max, y_max]] with x_max > x_min and y_max > y_min"
            )
        return self


#: A fixed obstacle for :func:`generate_circles`: (centre, radius) of a disc that contains it, and
#: its signed distance function (m, negative inside).
Fixed = tuple[tuple[float, float], float, Callable[[tuple[float, float]], float]]

#: Draws made at once (the stream is the same as one draw at a time).
_BLOCK = 4096


class _Buckets:
    """Discs hashed by square cells of side ``size`` (m).

    A disc is listed in the cell of its centre and in the 8 around it, so when ``size`` is at
    least the largest interaction distance every disc that can interact with a point is in the
    point's own cell: a query is one lookup and costs the discs nearby, not all discs.
    """

    def __init__(self, size: float) -> None:
        self.size = size
        self.cells: dict[tuple[int, int], list[tuple[float, float, float]]] = {}

    def key(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self.size), math.floor(y / self.size)

    def add(self, x: float, y: float, r: float) -> None:
        i, j = self.key(x, y)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                self.cells.setdefault((i + di, j + dj), []).append((x, y, r))

    def near(self, x: float, y: float) -> list[tuple[float, float, float]]:
        return self.cells.get(self.key(x, y), [])


def _reach(distance: float) -> float:
    """A bucket size safely above an interaction distance (covers the rounding of the tests)."""
    return distance * (1.0 + 1e-9) + 1e-9


def impossible(spec: RandomObstaclesConfig) -> str | None:
    """Why ``count`` circles cannot fit in ``area`` whatever the draws (``None`` if they might).

    Discs of radius ρ = min radius + min_gap / 2 around the centres are disjoint and lie in the area
    grown by ρ on every side, so their total area cannot exceed the grown area.
    """
    (x0, y0), (x1, y1) = spec.area
    rho = spec.radius[0] + spec.min_gap / 2
    room = (x1 - x0 + 2 * rho) * (y1 - y0 + 2 * rho)
    need = spec.count * math.pi * rho * rho
    if need > room:
        return (
            f"{spec.count} circles of radius >= {fmt_num(spec.radius[0])} m, {fmt_num(spec.min_gap)} m "
            "apart, "
            f"need at least {need:.4g} m^2 but the area offers {room:.4g} m^2 (lower count, radius or "
            "min_gap, or enlarge area)"
        )
    return None


def generate_circles(
    spec: RandomObstaclesConfig,
    starts: Sequence[Sequence[float]],
    robot_radius: float,
    goal_points: Sequence[Sequence[float]],
    fixed: Sequence[Fixed] = (),
) -> list[tuple[tuple[float, float], float]]:
    """The field's circles ``[((x, y), r), ...]``, drawn with ``numpy.random.default_rng(spec.seed)``.

    Each draw takes the centre x, y and (for a radius range) r from the stream in that order.

    Args:
        spec: the ``random_obstacles`` settings.
        starts: (N, 2) robot start positions; the circles keep ``clear_of_start_and_goal`` from the
            bodies (discs of ``robot_radius``).
        robot_radius: body radius in m.
        goal_points: goal position or waypoints (W, 2), kept as clear.
        fixed: the explicit obstacles (:data:`Fixed`); the new circles keep ``min_gap`` from them.

    Raises:
        ValueError: when fewer than ``spec.count`` circles fit in ``spec.max_attempts`` draws.
    """
    why = impossible(spec)
    if why is not None:
        raise ValueError(why)
    rng = np.random.default_rng(spec.seed)
    (x0, y0), (x1, y1) = spec.area
    lo, hi = spec.radius
    gap, clear = float(spec.min_gap), float(spec.clear_of_start_and_goal)
    keep = _Buckets(_reach(clear + hi + float(robot_radius)))
    for p in starts:
        keep.add(float(p[0]), float(p[1]), float(robot_radius))
    for p in goal_points:
        keep.add(float(p[0]), float(p[1]), 0.0)
    others = _Buckets(_reach(2 * hi + gap))
    fixed_c = np.array([[c[0], c[1], rad] for c, rad, _ in fixed], dtype=float).reshape(-1, 3)
    placed: list[tuple[tuple[float, float], float]] = []
    per_draw = 3 if hi > lo else 2
    attempts = 0
    while len(placed) < spec.count and attempts < spec.max_attempts:
        block = rng.random(per_draw * min(_BLOCK, spec.max_attempts - attempts)).reshape(-1, per_draw)
        for u in block.tolist():
            if len(placed) >= spec.count:
                break
            attempts += 1
            cx, cy = x0 + (x1 - x0) * u[0], y0 + (y1 - y0) * u[1]
            r = lo + (hi - lo) * u[2] if per_draw == 3 else float(lo)
            if any(math.hypot(cx - px, cy - py) - r - pr < clear for px, py, pr in keep.near(cx, cy)):
                continue
            if any(math.hypot(cx - qx, cy - qy) - r - qr < gap for qx, qy, qr in others.near(cx, cy)):
                continue
            if len(fixed) and _too_close(cx, cy, r, gap, fixed, fixed_c):
                continue
            placed.append(((cx, cy), r))
            others.add(cx, cy, r)
    if len(placed) < spec.count:
        raise ValueError(
            f"only {len(placed)} of {spec.count} circles fit in {spec.max_attempts} draws "
            "(lower count, radius, min_gap or clear_of_start_and_goal, or enlarge area)"
        )
    return placed


def _too_close(cx: float, cy: float, r: float, gap: float, fixed: Sequence[Fixed], discs: np.ndarray) -> bool:
    """Whether the circle (cx, cy, r) comes within ``gap`` of a fixed obstacle.

    Only obstacles whose bounding disc comes that close can (the distance to a shape is at least
    the distance to a disc that contains it); the rest are skipped in one vectorized test.
    """
    bound = np.hypot(cx - discs[:, 0], cy - discs[:, 1]) - discs[:, 2] - r
    slack = 1e-9 * (1.0 + abs(cx) + abs(cy) + r)
    return any(fixed[k][2]((cx, cy)) - r < gap for k in np.flatnonzero(bound < gap + slack).tolist())
