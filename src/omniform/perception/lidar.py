"""A 2D lidar as perception reads it: its parameters and beam geometry (RPLidar A1 defaults).

This describes a real lidar as well as the simulated one (:mod:`omniform.simulation.sensors.lidar`
casts the rays). Conventions (match ROS ``sensor_msgs/LaserScan``):

* Beam ``j`` points at angle ``angle_min + j * angle_increment`` in the **lidar frame**; with the
  defaults ``angle_min = −π`` and ``angle_increment = 2π / beams`` (360 beams at 1°), so beam 0
  looks backwards (−180°), beam 180 straight ahead (+x of the robot) and beam 270 to the left (+y).
* The lidar frame is the robot (body) frame shifted by ``mount_offset`` (x forward, y left, in m)
  and rotated by ``mount_yaw`` (rad). The body frame is the world frame rotated by the robot's
  heading (yaw, rad, counter-clockwise).
* Ranges are in m. ``inf`` means "no return": nothing within ``max_range``, a dropout, or a
  reading outside [``min_range``, ``max_range``] (a real RPLidar cannot measure closer than its
  minimum range, so a too-close return is no return, not 0).

A real ``LaserScan`` gives ``beams = len(ranges)``, ``fov = beams * angle_increment``,
``angle_min``, ``min_range``/``max_range`` = ``range_min``/``range_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TWO_PI", "LidarConfig", "beam_angles"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class LidarConfig:
    """Lidar parameters; defaults are the RPLidar A1 (SPEC §2).

    Attributes:
        beams: number of beams per scan.
        fov: angular field of view in rad (2π = full circle).
        min_range: closest measurable range in m; closer returns are reported as ``inf``.
        max_range: farthest measurable range in m; nothing hit within it gives ``inf``.
        rate_hz: scan rate in Hz (5.5 typical, 1–10 possible); the simulator scans every 1/rate_hz s.
        noise_sd_rel: Gaussian range noise standard deviation as a fraction of the true range
            (0.01 = 1 % of range).
        dropout: probability that a beam with a return reports ``inf`` instead.
        shroud_radius: radius in m of the cylinder around each robot that other lidars see.
        mount_offset: (x, y) position of the lidar in the robot's body frame in m.
        mount_yaw: rotation of the lidar frame relative to the body frame in rad.
        angle_min: angle of beam 0 in the lidar frame in rad; ``None`` means ``−fov/2``.
    """

    beams: int = 360
    fov: float = TWO_PI
    min_range: float = 0.15
    max_range: float = 12.0
    rate_hz: float = 5.5
    noise_sd_rel: float = 0.01
    dropout: float = 0.01
    shroud_radius: float = 0.1
    mount_offset: tuple[float, float] = (0.0, 0.0)
    mount_yaw: float = 0.0
    angle_min: float | None = None

    def __post_init__(self) -> None:
        if self.beams < 1:
            raise ValueError(f"beams must be >= 1, got {self.beams}")
        if not 0.0 < self.fov <= TWO_PI + 1e-12:
            raise ValueError(f"fov must be in (0, 2π], got {self.fov}")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}")
        if self.noise_sd_rel < 0.0:
            raise ValueError(f"noise_sd_rel must be >= 0, got {self.noise_sd_rel}")
        if not 0.0 <= self.dropout <= 1.0:
            raise ValueError(f"dropout must be in [0, 1], got {self.dropout}")
        if self.shroud_radius < 0.0:
            raise ValueError(f"shroud_radius must be >= 0, got {self.shroud_radius}")
        if self.rate_hz <= 0.0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams in rad (``fov / beams``, ROS ``angle_increment``)."""
        return self.fov / self.beams

    @property
    def first_angle(self) -> float:
        """Angle of beam 0 in the lidar frame in rad (ROS ``angle_min``)."""
        return -0.5 * self.fov if self.angle_min is None else float(self.angle_min)

    @property
    def full_circle(self) -> bool:
        """Whether the beams wrap around (beam ``beams − 1`` is next to beam 0)."""
        return abs(self.fov - TWO_PI) < 1e-9

    @property
    def period(self) -> float:
        """Time between scans in s."""
        return 1.0 / self.rate_hz

    def noiseless(self) -> LidarConfig:
        """The same lidar without range noise and dropouts."""
        return LidarConfig(
            beams=self.beams, fov=self.fov, min_range=self.min_range, max_range=self.max_range,
            rate_hz=self.rate_hz, noise_sd_rel=0.0, dropout=0.0, shroud_radius=self.shroud_radius,
            mount_offset=self.mount_offset, mount_yaw=self.mount_yaw, angle_min=self.angle_min,
        )


def beam_angles(cfg: LidarConfig, body_frame: bool = False) -> np.ndarray:
    """(beams,) beam angles in rad: in the lidar frame, or in the body frame (``+ mount_yaw``)."""
    a = cfg.first_angle + cfg.angle_increment * np.arange(cfg.beams)
    return a + cfg.mount_yaw if body_frame else a
