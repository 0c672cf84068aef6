"""The ``sensing`` section of a scenario: ideal sensing, or a simulated lidar and perception.

Units: metres, seconds, radians. With ``mode: ideal`` (the default) the other keys are ignored.
With ``mode: lidar`` every robot carries a simulated 2D lidar (RPLidar A1 defaults, SPEC §2) and
the controllers get neighbours and obstacle points from perception of its scans
(:mod:`omniform.perception`, docs/perception.md).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from .common import Bool, Int, Num, Point, StrictModel, fmt_num, problem
from .limits import MAX_SEED, MAX_STEPS
from .registered import SensingName

__all__ = ["LidarSensingConfig", "PerceptionConfig", "SensingConfig"]


class LidarSensingConfig(StrictModel):
    """The simulated lidar of every robot (``sensing.lidar``), RPLidar A1 defaults."""

    beams: Int = Field(default=360, ge=1, le=100_000, description="Beams per scan; default 360 (1°).")
    fov: Num = Field(
        default=2.0 * math.pi,
        gt=0,
        le=2.0 * math.pi + 1e-9,
        description="Field of view (rad), centred on the lidar's forward axis; default 2π (full circle).",
    )
    min_range: Num = Field(
        default=0.15, ge=0, description="Closest measurable range (m); closer returns read as none; 0.15."
    )
    max_range: Num = Field(default=12.0, gt=0, description="Farthest measurable range (m); default 12.")
    rate_hz: Num = Field(
        default=5.5,
        gt=0,
        description="Scans per second (Hz), at most 1/sim.dt; default 5.5. Between scans the controllers "
        "keep the last scan.",
    )
    noise_sd_rel: Num = Field(
        default=0.01,
        ge=0,
        le=1,
        description="Gaussian range noise SD as a share of the range, at most 1 (beyond, a return says "
        "nothing about the range); default 0.01 (1 %).",
    )
    dropout: Num = Field(
        default=0.01, ge=0, le=1, description="Probability that a return reads as none (inf); default 0.01."
    )
    shroud_radius: Num = Field(
        default=0.1, ge=0, description="Radius of the cylinder around each robot that other lidars see (m)."
    )
    mount_offset: Point = Field(
        default=(0.0, 0.0), description="Lidar position in the robot frame [x forward, y left] (m); [0, 0]."
    )
    mount_yaw: Num = Field(default=0.0, description="Lidar rotation against the robot frame (rad); 0.")
    noise_seed: Int | None = Field(
        default=None,
        ge=0,
        le=MAX_SEED,
        description="Base seed of the range noise; default null = the episode seed (sim.seed + episode), "
        "so an episode's noise does not depend on the batch. Set it to redraw the noise with the same "
        "starts.",
    )

    @model_validator(mode="after")
    def _ranges(self) -> LidarSensingConfig:
        if self.min_range >= self.max_range:
            raise problem(
                "min_range",
                f"must be < max_range ({fmt_num(self.min_range)} >= {fmt_num(self.max_range)})",
            )
        return self


class PerceptionConfig(StrictModel):
    """Perception of the scans (``sensing.perception``), see docs/perception.md."""

    gate: Num = Field(
        default=0.5,
        gt=0,
        description="Largest distance of a tracked neighbour's prediction to its match (m); default 0.5.",
    )
    recover_gate: Num = Field(
        default=0.8, gt=0, description="The same for re-acquiring a lost neighbour (m); default 0.8."
    )
    acquire_gate: Num = Field(
        default=1.0,
        gt=0,
        description="The same for a neighbour not seen yet, around its start prediction (m); default 1.",
    )
    lost_after: Int = Field(
        default=3,
        ge=1,
        le=MAX_STEPS,
        description="Scans without a match before a neighbour counts as lost; default 3.",
    )
    start_prior: Literal["start", "formation", "none"] = Field(
        default="start",
        description="Where neighbours are expected at the first scan: start (the nominal robots.start "
        "offsets) | formation (the desired offsets) | none (identified by motion only); not used when "
        "3*sqrt(2)*robots.start_noise_sd exceeds acquire_gate; default start.",
    )
    identify_gate: Num = Field(
        default=0.2,
        ge=0,
        description="Identification by motion of a teammate not seen yet: largest distance of a cluster "
        "from where the teammate's broadcast odometry says it went (m), also the identity check of "
        "identified teammates; 0 = off; default 0.2.",
    )
    identify_distance: Num = Field(
        default=0.5,
        gt=0,
        description="A teammate is identified with the cluster that moved like its broadcast odometry "
        "for this distance (m) more than any other cluster; default 0.5.",
    )
    identify_speed: Num = Field(
        default=0.1,
        ge=0,
        description="Identification manoeuvre (m/s): while a robot has identified none of its graph "
        "neighbours it drifts along its own ray of the formation (p*_i − p*_cen), the robot farthest "
        "from the centre at this speed, so teammates that would otherwise all move alike become "
        "tellable apart; 0 = off; default 0.1.",
    )
    max_obstacles: Int = Field(
        default=16,
        ge=1,
        le=100_000,
        description="Obstacle points kept per robot and scan, nearest first, at most one per beam "
        "(100000); default 16.",
    )
    fit_range: Num = Field(
        default=2.0,
        gt=0,
        description="Obstacle clusters nearer than this (m) get a fitted outline (circle or polyline) "
        "and its closest point; farther ones their closest return; default 2.",
    )
    compensate_motion: Bool = Field(
        default=True,
        description="Between scans, shift the last scan's points by the robot's own odometry; default true.",
    )
    broadcast_motion: Bool = Field(
        default=True,
        description="Teammates report their own odometry displacement (broadcast with zeta over the graph): "
        "held neighbours move by it between scans and trackers predict hidden teammates with it; "
        "default true.",
    )
    odometry_gain: Num = Field(
        default=0.5,
        gt=0,
        le=1,
        description="With broadcast_motion, a neighbour matched on consecutive scans is estimated as its "
        "dead-reckoned position moved toward the new fit by this share (averages the range noise; "
        "1 = the raw fit); default 0.5.",
    )
    neighbour_velocity_gain: Num = Field(
        default=0.0,
        ge=0,
        le=1,
        description="Between scans also extrapolate each neighbour with its velocity from the last two "
        "scans, smoothed with this gain (0 = off, the default; 1 = the last difference).",
    )


class SensingConfig(StrictModel):
    """Sensing (scenario key ``sensing``)."""

    mode: SensingName = Field(
        default="ideal", description="A registered sensing mode: ideal | lidar | a plugin's; default ideal."
    )
    lidar: LidarSensingConfig = Field(
        default_factory=LidarSensingConfig, description="The simulated lidar (mode lidar)."
    )
    perception: PerceptionConfig = Field(
        default_factory=PerceptionConfig, description="Perception of the scans (mode lidar)."
    )
