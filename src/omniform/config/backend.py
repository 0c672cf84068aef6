"""Simulation backend choice and the MuJoCo physics settings (scenario keys ``backend``, ``mujoco``).

``backend: batch`` (the default) runs the 2D batch engine; ``backend: mujoco`` builds the world as a
MuJoCo model and simulates every robot as a rigid Nexus body with contacts (see docs/mujoco.md).
The ``mujoco`` section is read only by the MuJoCo backend; its defaults are the Nexus robot of
SPEC §2 (0.425 × 0.375 × 0.1 m, 20 kg).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from .common import Int, Num, Size3, StrictModel, fmt_num, problem
from .limits import MAX_VIDEO_SIDE

#: Height of the chassis bottom above the floor (m): the wheel radius of the Nexus.
GROUND_CLEARANCE = 0.05


class OdometryConfig(StrictModel):
    """Drift of the odometry the controllers read (``mujoco.odometry``); zero = the true body pose.

    The error is a random walk, like wheel odometry: over a distance D travelled the position error
    has SD ``position_sd`` · √D per axis, and the heading error SD ``yaw_sd`` · √(angle turned) plus
    ``yaw_sd_per_m`` · √D; the robot integrates its motion with its drifted heading.
    """

    position_sd: Num = Field(
        default=0.0, ge=0, description="Position drift (m per √m travelled, per axis); default 0."
    )
    yaw_sd: Num = Field(default=0.0, ge=0, description="Heading drift (rad per √rad turned); default 0.")
    yaw_sd_per_m: Num = Field(
        default=0.0, ge=0, description="Heading drift from travel (rad per √m travelled); default 0."
    )

    @property
    def noisy(self) -> bool:
        """Whether any drift is configured."""
        return self.position_sd > 0 or self.yaw_sd > 0 or self.yaw_sd_per_m > 0


class MujocoConfig(StrictModel):
    """MuJoCo physics settings (scenario key ``mujoco``, used with ``backend: mujoco``)."""

    timestep: Num = Field(
        default=0.005,
        gt=0,
        description="Physics time step (s); sim.dt must be a whole multiple of it, at most 1000 of them; "
        "default 0.005.",
    )
    body_size: Size3 = Field(
        default=(0.425, 0.375, 0.1), description="Nexus chassis length, width, height (m); default the Nexus."
    )
    body_mass: Num = Field(default=20.0, gt=0, description="Robot mass (kg); default 20.")
    servo_gain: Num = Field(
        default=1000.0,
        gt=0,
        description="Velocity servo gain k_v of the x/y actuators (N·s/m): force = k_v (v_ref − v); "
        "the response time constant is body_mass / servo_gain; default 1000 (0.02 s).",
    )
    force_limit: Num = Field(
        default=100.0, gt=0, description="Force limit of each x/y actuator (N); default 100 (5 m/s² at 20 kg)"
    )
    yaw_servo_gain: Num = Field(
        default=20.0, gt=0, description="Velocity servo gain of the yaw actuator (N·m·s/rad); default 20."
    )
    torque_limit: Num = Field(default=10.0, gt=0, description="Yaw torque limit (N·m); default 10.")
    wheel_damping: Num = Field(
        default=5.0,
        ge=0,
        description="Viscous resistance of the wheels on the x/y motion (N·s/m, joint damping); with the "
        "servo it costs servo_gain / (servo_gain + wheel_damping) of the set speed; default 5 (0.5 %).",
    )
    friction: Num = Field(
        default=0.5, ge=0, description="Sliding friction coefficient of body–obstacle contacts; default 0.5."
    )
    obstacle_height: Num = Field(default=0.5, gt=0, description="Height of every obstacle (m); default 0.5.")
    wall_thickness: Num = Field(
        default=0.02,
        gt=0,
        description="Thickness of wall segments for contacts and drawing (m); the lidar sees the "
        "segment itself (zero thickness, as in the 2D engine); default 0.02.",
    )
    shroud_height: Num = Field(
        default=0.1,
        gt=0,
        description="Height of the lidar shroud cylinder on top of the chassis (m); the lidar scans at "
        "its middle; default 0.1.",
    )
    odometry: OdometryConfig = Field(default_factory=OdometryConfig, description="Odometry noise.")
    camera: Literal["top", "chase"] = Field(
        default="top",
        description="Video camera: top (the whole scene from above) | chase (follows the centroid); "
        "default top.",
    )
    video_size: tuple[Int, Int] = Field(
        default=(640, 480),
        description="Video width and height in pixels (multiples of 16, at most 4096); default 640x480.",
    )
    video_fps: Num = Field(default=20.0, gt=0, description="Video frames per second of sim time; default 20.")

    @property
    def body_circumradius(self) -> float:
        """Half the diagonal of the chassis footprint (m): the disc that covers the body."""
        return 0.5 * math.hypot(float(self.body_size[0]), float(self.body_size[1]))

    @model_validator(mode="after")
    def _check(self) -> MujocoConfig:
        w, h = self.video_size
        if w < 16 or h < 16 or w % 16 or h % 16:
            raise problem("video_size", f"needs multiples of 16 >= 16, got {w}x{h}")
        if max(w, h) > MAX_VIDEO_SIDE:
            raise problem(
                "video_size",
                f"at most {MAX_VIDEO_SIDE} pixels per side (the offscreen frame buffer), got {w}x{h}",
            )
        if self.body_size[2] <= 0 or min(self.body_size) <= 0:
            raise problem("body_size", f"extents must be > 0, got {self.body_size}")
        chassis_top = GROUND_CLEARANCE + self.body_size[2]
        if self.obstacle_height <= chassis_top + self.shroud_height / 2:
            raise problem(
                "obstacle_height",
                f"must exceed the lidar height {fmt_num(chassis_top + self.shroud_height / 2)} m so the "
                f"lidars see the obstacles (got {fmt_num(self.obstacle_height)})",
            )
        return self

