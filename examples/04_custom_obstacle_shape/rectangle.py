"""An obstacle shape registered from a plugin: ``rectangle: {center, size, angle}``.

A shape is a pydantic model (its fields are validated like every scenario key, errors name the
path) with ``lower()``, which returns the primitive obstacles it stands for (``circle``,
``polygon``, ``segment``); every engine, the lidar and MuJoCo then see those primitives, and a
``motion`` given with the shape moves them together.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

import omniform


class Rectangle(BaseModel):
    """A rectangle of ``size`` [length, width] (m) centred at ``center``, turned by ``angle`` (rad)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    center: tuple[float, float] = Field(description="Centre [x, y] (m).")
    size: tuple[float, float] = Field(description="[length, width] (m), both > 0.")
    angle: float = Field(default=0.0, description="Rotation (rad, counter-clockwise); default 0.")

    def model_post_init(self, _: object) -> None:
        if min(self.size) <= 0:
            raise ValueError(f"size must be > 0 in both directions, got {list(self.size)}")

    def lower(self) -> list[dict]:
        c, s = math.cos(self.angle), math.sin(self.angle)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        cx, cy = self.center
        return [{"polygon": [[cx + c * x - s * y, cy + s * x + c * y] for x, y in corners]}]


omniform.register_shape("rectangle", Rectangle, doc="example: a turned rectangle")
