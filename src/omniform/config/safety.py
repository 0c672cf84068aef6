"""The safety filter's keys (``controller.safety``; docs/safety.md).

The filter replaces each robot's command by the closest command (least squares) that keeps a
braking-distance barrier to every obstacle point and teammate it senses, within the actuator's
speed and acceleration limits (``actuator.max_speed``, ``actuator.max_accel``). Units: metres,
seconds.
"""

from __future__ import annotations

from pydantic import Field

from .common import Bool, Int, Num, StrictModel


class SafetyConfig(StrictModel):
    """The safety filter on every command (scenario key ``controller.safety``)."""

    enabled: Bool | None = Field(
        default=None,
        description="Filter every command; default null = the variant's choice (on in default, off in "
        "thesis, which stays the equations as written).",
    )
    margin: Num = Field(
        default=0.05,
        ge=0,
        description="Clearance kept beyond the bodies (m): covers the sensing error bound of the "
        "obstacle points and teammate positions, and the velocity estimate's lag; default 0.05.",
    )
    share: Num = Field(
        default=0.5,
        gt=0,
        le=1,
        description="Share of the allowed closing speed between two robots that each robot takes "
        "(dimensionless, in (0, 1]); two robots running the filter never collide while share <= 0.5; "
        "default 0.5.",
    )
    braking_share: Num = Field(
        default=0.5,
        gt=0,
        le=1,
        description="Share of actuator.max_accel the braking-distance barrier counts on for braking "
        "(dimensionless, in (0, 1]): the robot can then brake for every obstacle and teammate at once "
        "whose directions lie within a cone of half-angle arccos(share) (0.5: 60 degrees, so a 90 "
        "degree corner needs no more than the limit); default 0.5.",
    )
    polygon_sides: Int = Field(
        default=24,
        ge=8,
        le=64,
        description="Sides of the regular polygons inscribed in the speed circle (radius "
        "actuator.max_speed) and in the acceleration circle (radius actuator.max_accel x the control "
        "period) that bound the command; 8..64, default 24 (0.86 % below the circle at worst).",
    )
    velocity_gain: Num = Field(
        default=5.0,
        ge=0,
        description="Rate of the low-pass filter on the velocity of each sensed obstacle point and "
        "teammate, estimated from its displacement between control steps (1/s; the estimate's time "
        "constant is 1/gain); 0 = treat everything sensed as static; default 5.",
    )
    match_distance: Num = Field(
        default=0.2,
        gt=0,
        description="Farthest a sensed point may have moved since the previous control step to count "
        "as the same point (m); farther, it is new and its velocity starts at 0; default 0.2.",
    )
    range: Num = Field(
        default=1.5,
        gt=0,
        description="Gap from the robot's body (m) within which the fused kernel passes obstacle points "
        "and teammates to the filter (other sensing passes what it senses); must exceed the braking "
        "distance from the largest closing speed, (V + w)·T + (V + w)²/(2·a_b) = 1.12 m for the Nexus "
        "(V = 0.7 m/s) against an obstacle walking at w = 0.35 m/s; default 1.5.",
    )
    escape_time: Num = Field(
        default=1.0,
        ge=0,
        description="Extra gap kept from an approaching obstacle, as time at its estimated approach "
        "speed (s): the gap counted is shortened by escape_time x approach speed, so a robot leaves "
        "room to get out of a walking obstacle's way before it is pinned against another one; 0 = "
        "only the braking distance; default 1.",
    )
