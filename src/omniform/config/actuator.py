"""The robots' motion sections of a scenario: the velocity profile (``actuator``, thesis §4.2.2)
and the mecanum base geometry (``robot``). Units: metres, seconds."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from .common import Bool, Num, StrictModel, fmt_num, problem


class ActuatorConfig(StrictModel):
    """Velocity profile of the robots (scenario key ``actuator``, thesis §4.2.2)."""

    enabled: Bool = Field(default=True, description="Apply the profile (false = ideal p' = u); default true.")
    max_speed: Num = Field(default=0.7, gt=0, description="Maximum speed (m/s); default 0.7.")
    max_accel: Num | None = Field(
        default=1.0,
        gt=0,
        description="Largest change of the applied velocity vector per second (m/s^2), > 0; null = no "
        "limit over time (the speed cap alone, as in the thesis' numerical example); default 1.0. "
        "Not the 'acceleration of 1 m/s^2' of thesis §4.2.2, which is the unit slope of the input -> "
        "speed map (docs/controller.md).",
    )
    deadzone: Num = Field(
        default=0.03, ge=0, description="Commands below this speed give 0 (m/s); default 0.03."
    )
    min_speed: Num = Field(
        default=0.1, ge=0, description="Minimum speed above the deadzone (m/s); default 0.1."
    )
    s_curve_width: Num = Field(
        default=0.0025,
        gt=0,
        description="Width of the logistic S-curve just above the deadzone (m/s); default 0.0025.",
    )

    @property
    def accel_limit(self) -> float:
        """``max_accel`` as a number (m/s^2): ``inf`` when there is no limit (null)."""
        return math.inf if self.max_accel is None else float(self.max_accel)

    @model_validator(mode="after")
    def _ordered(self) -> ActuatorConfig:
        for low, high in (("deadzone", "min_speed"), ("min_speed", "max_speed")):
            a, b = getattr(self, low), getattr(self, high)
            if a > b:
                raise problem(low, f"must be <= {high} ({fmt_num(a)} > {fmt_num(b)})")
        return self


class RobotModelConfig(StrictModel):
    """Mecanum base geometry (scenario key ``robot``), Nexus robot values."""

    wheel_base: Num = Field(default=0.30, gt=0, description="Wheel span l_x + l_y (m); default 0.30.")
    wheel_radius: Num = Field(default=0.05, gt=0, description="Wheel radius (m); default 0.05.")
