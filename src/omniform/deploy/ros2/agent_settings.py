"""The ROS 2 agent's settings and what it checks before it runs (free of ROS)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from omniform.config import Scenario
from omniform.perception import LidarConfig

__all__ = ["CENTROIDS", "CONTROLLERS", "AgentSettings", "Warning_", "centroid_source", "check_scenario"]

#: centroid sources that need no master (``coordinator`` does)
CENTROIDS = ("local", "consensus")
#: controllers with a per-robot law the agent runs
CONTROLLERS = ("reactive", "dwa")
# settings that are times or rates, checked at construction
PERIODS = (
    "control_rate",
    "link_latency",
    "motion_timeout",
    "scan_timeout",
    "odom_timeout",
    "neighbour_timeout",
)
NON_NEGATIVE = ("control_rate", "link_latency")


@dataclass(frozen=True)
class AgentSettings:
    """Settings of one agent (ROS parameters of the same names override them).

    Attributes:
        robot: index i of the robot in the scenario.
        centroid: ``local`` or ``consensus`` (no master); default the scenario's
            ``controller.centroid`` when it is one of them, else ``local``.
        scan_timeout: s without a scan before the robot stops; default 0.6 (≈ 3 periods at 5.5 Hz).
        odom_timeout: s without odometry before the robot stops; default 0.25.
        neighbour_timeout: s without a graph neighbour's ζ before ``neighbour_lost``; default 1.0.
        prior: ``start`` (the neighbours are expected where the scenario's ``robots.start`` puts them)
            or ``formation`` (at the desired offsets): the tracker's initial predictions.
        lidar: the lidar geometry (beams, angles, range limits, rate, mount, the others' shroud
            radius) until the first scan tells it; default None: the scenario's ``sensing.lidar``.
        odom_origin: (x, y, yaw) of the odometry frame in the scenario's world frame; zero when the
            odometry is already in the world frame (the bridge), a robot's start pose on hardware.
        sample_gain: κ of the sampled-data limit on the formation gain, c_f ≤ κ / (2 T d_i) with T
            :attr:`AgentCore.loop_period` and d_i = Σ_j w_ij (0 = no limit); default None: the
            scenario's ``controller.fixes.sampled_gain`` (``control.gains.formation_gain``).
        control_rate: Hz at which the command is recomputed between scans (:meth:`AgentCore.on_tick`)
            from the last scan moved by odometry: the robot's own, and with ``broadcast_motion`` the
            displacement its teammates broadcast (as ``sensing.mode: lidar`` in the simulators);
            default 50. 0: a command per scan only, held until the next.
        broadcast_motion: use the teammates' relayed odometry (:meth:`AgentCore.on_motion`); default
            the scenario's ``sensing.perception.broadcast_motion``.
        motion_timeout: s after which a teammate's relayed pose is too old to move its estimate;
            default 0.5.
        link_latency: s of delay the formation gain bound allows for on top of the control period
            when commands run between scans (odometry and broadcasts over the network); default
            0.02. See :attr:`AgentCore.loop_period`.
    """

    robot: int
    centroid: str | None = None
    scan_timeout: float = 0.6
    odom_timeout: float = 0.25
    neighbour_timeout: float = 1.0
    prior: str = "start"
    lidar: LidarConfig | None = None
    odom_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sample_gain: float | None = None
    control_rate: float = 50.0
    broadcast_motion: bool | None = None
    motion_timeout: float = 0.5
    link_latency: float = 0.02


@dataclass(frozen=True)
class Warning_:
    """An active warning: ``code`` is stable (waiting, scan_stale, scan_invalid, blind, odom_stale,
    odom_invalid, odom_jump, neighbour_lost, neighbour_invalid, neighbour_halted, stalled,
    unreachable; docs/ros2.md), ``message`` names the cause and says what to do."""

    code: str
    message: str


def check_scenario(scenario: Scenario) -> None:
    """Raise ValueError if the agent cannot run this scenario's controller."""
    if scenario.controller.type not in CONTROLLERS:
        raise ValueError(
            f"controller.type: {scenario.controller.type} is not available in the ROS agent; "
            f"use one of {', '.join(CONTROLLERS)}"
        )


def centroid_source(scenario: Scenario, settings: AgentSettings) -> str:
    """The centroid source the agent runs with, after checking every setting.

    Raises:
        ValueError: the controller has no agent, the robot does not exist, the source needs a master,
            an unknown prior, or a time or rate that is negative, zero or not finite (naming it).
    """
    check_scenario(scenario)
    n = scenario.n_robots
    if not 0 <= settings.robot < n:
        raise ValueError(f"robot {settings.robot} does not exist: the scenario has robots 0..{n - 1}")
    c = scenario.controller.centroid
    centroid = settings.centroid or (c if c in CENTROIDS else "local")
    if centroid not in CENTROIDS:
        raise ValueError(f"centroid source {centroid!r} needs a master; use one of {', '.join(CENTROIDS)}")
    if settings.prior not in ("start", "formation"):
        raise ValueError(f"prior must be 'start' or 'formation', got {settings.prior!r}")
    for name in PERIODS:
        v = float(getattr(settings, name))
        if not math.isfinite(v) or v < 0 or (v == 0 and name not in NON_NEGATIVE):
            kind = "non-negative" if name in NON_NEGATIVE else "positive"
            raise ValueError(f"{name} must be a {kind} finite number, got {v}")
    return centroid
