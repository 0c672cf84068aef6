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
how many fitted). The generated circles follow the explicit ``world.obstacles`` in obstacle order;
a dumped scenario keeps only the ``random_obstacles`` key, so it loads back to the same field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, Field, model_validator

from .common import MODEL_CONFIG, Int, Num, Point, fmt_num, problem, short_repr


def _radius_before(value: Any) -> Any:
    """``radius``: one number > 0, or ``[min, max]`` with 0 < min <= max."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (value, value)
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return tuple(value)
    raise problem("", f"expected a radius > 0 or a range [min, max], got {short_repr(value)}")


class RandomObstaclesConfig(BaseModel):
    """A seeded field of random circles (``world.random_obstacles``)."""

    model_config = MODEL_CONFIG

    count: Int = Field(ge=1, description="Number of circles to place, >= 1. Required.")
    radius: Annotated[tuple[Num, Num], BeforeValidator(_radius_before)] = Field(
        description="Circle radius (m): one number, or [min, max] drawn uniformly. Required."
    )
    area: tuple[Point, Point] = Field(
        description="[[x_min, y_min], [x_max, y_max]] the centres are drawn in (m). Required."
    )
    seed: Int = Field(
        default=0, ge=0, description="Seed of the field (the same in every episode); default 0."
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
        default=100000, ge=1, description="Draws allowed in all before giving up; default 100000."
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


def generate_circles(
    spec: RandomObstaclesConfig,
    starts: Sequence[Sequence[float]],
    robot_radius: float,
    goal_points: Sequence[Sequence[float]],
    distance_to_fixed: Callable[[tuple[float, float]], float] | None = None,
) -> list[tuple[tuple[float, float], float]]:
    """The field's circles ``[((x, y), r), ...]``, drawn with ``numpy.random.default_rng(spec.seed)``.

    Args:
        spec: the ``random_obstacles`` settings.
        starts: (N, 2) robot start positions; the circles keep ``clear_of_start_and_goal`` from the
            bodies (discs of ``robot_radius``).
        robot_radius: body radius in m.
        goal_points: goal position or waypoints (W, 2), kept as clear.
        distance_to_fixed: distance (m) from a point to the nearest explicit obstacle (negative
            inside one); the new circles keep ``min_gap`` from those obstacles too.

    Raises:
        ValueError: when fewer than ``spec.count`` circles fit in ``spec.max_attempts`` draws.
    """
    rng = np.random.default_rng(spec.seed)
    (x0, y0), (x1, y1) = spec.area
    lo, hi = spec.radius
    keep = [(tuple(map(float, p)), float(robot_radius)) for p in starts]
    keep += [(tuple(map(float, p)), 0.0) for p in goal_points]
    placed: list[tuple[tuple[float, float], float]] = []
    attempts = 0
    while len(placed) < spec.count and attempts < spec.max_attempts:
        attempts += 1
        cx, cy = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        r = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        if any(math.hypot(cx - p[0], cy - p[1]) - r - pr < spec.clear_of_start_and_goal for p, pr in keep):
            continue
        if any(math.hypot(cx - c[0], cy - c[1]) - r - cr < spec.min_gap for c, cr in placed):
            continue
        if distance_to_fixed is not None and distance_to_fixed((cx, cy)) - r < spec.min_gap:
            continue
        placed.append(((cx, cy), r))
    if len(placed) < spec.count:
        raise ValueError(
            f"only {len(placed)} of {spec.count} circles fit in {spec.max_attempts} draws "
            "(lower count, radius, min_gap or clear_of_start_and_goal, or enlarge area)"
        )
    return placed
