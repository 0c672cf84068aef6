"""The agent node's ROS parameters: names, defaults, and their parsing into settings (free of ROS).

Every parameter is declared with dynamic typing, so ``control_rate:=50`` (an integer to ROS) is as
good as ``50.0``, and a value of the wrong kind (``neighbour_timeout:=abc``) is an error that names
the parameter and what it expects instead of an rclpy traceback.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from omniform.config import Scenario
from omniform.deploy.ros2.agent_settings import AgentSettings

__all__ = ["NAMES", "REPORTED", "NodeParams", "defaults", "parse", "reported", "unknown"]

#: parameters that are numbers (s or Hz), with their meaning for the error messages
NUMBERS = {
    "scan_timeout": "s",
    "odom_timeout": "s",
    "neighbour_timeout": "s",
    "shroud_radius": "m",
    "sample_gain": "(< 0: the scenario's)",
    "control_rate": "Hz",
    "motion_timeout": "s",
    "link_latency": "s",
    "watchdog_rate": "Hz",
    "status_rate": "Hz",
}
TEXTS = ("centroid", "prior", "broadcast_motion")
POSES = ("odom_origin", "lidar_mount")
#: read-only parameters the agent reports from the scenario's payload (docs/transport.md): the
#: formation error bound the payload's geometry allows (m) and the acceleration limit its commands
#: keep (m/s², μ g with ``payload.limit_accel``); -1 without a payload / without a limit
REPORTED = ("payload_formation_bound", "payload_edge_bound", "payload_max_accel")
NAMES = (*NUMBERS, *TEXTS, *POSES, *REPORTED)
#: parameters ROS itself declares on every node
ROS_OWN = ("use_sim_time",)


@dataclass(frozen=True)
class NodeParams:
    """What the node reads besides the agent's settings.

    Attributes:
        shroud_radius: the other robots' lidar shroud radius (m), for the lidar read from a scan.
        lidar_mount: (x, y, yaw) of the lidar in ``base_link`` (m, rad).
        watchdog_rate, status_rate: Hz of the watchdog and of the status publication.
    """

    shroud_radius: float
    lidar_mount: tuple[float, float, float]
    watchdog_rate: float
    status_rate: float


def defaults(scenario: Scenario) -> dict[str, Any]:
    """Every parameter's default: the lidar's shroud and mount are the scenario's ``sensing.lidar``."""
    lidar = scenario.sensing.lidar
    return {
        "centroid": "",
        "scan_timeout": 0.6,
        "odom_timeout": 0.25,
        "neighbour_timeout": 1.0,
        "prior": "start",
        "odom_origin": [0.0, 0.0, 0.0],
        "shroud_radius": float(lidar.shroud_radius),
        "lidar_mount": [float(lidar.mount_offset[0]), float(lidar.mount_offset[1]), float(lidar.mount_yaw)],
        "sample_gain": -1.0,
        "control_rate": 50.0,
        "broadcast_motion": "",
        "motion_timeout": 0.5,
        "link_latency": 0.02,
        "watchdog_rate": 10.0,
        "status_rate": 2.0,
    }


def reported(scenario: Scenario) -> dict[str, float]:
    """The read-only :data:`REPORTED` parameters' values: with a payload, the formation error bound
    δ·sqrt(λ₂/E) of ``config.payload.formation_error_bound`` (m), the bound on every graph edge's
    error the agent's safety filter keeps (``config.payload.edge_error_bound``, barrier B5; -1 with
    ``payload.hold_formation`` false or the filter off) and the commands' acceleration limit
    (``actuator.max_accel`` after the μ g cap, m/s²; -1 for none); all -1 without a payload."""
    if scenario.payload is None:
        return dict.fromkeys(REPORTED, -1.0)
    from omniform.config.payload import edge_error_bound, formation_error_bound
    from omniform.control.safety.params import safety_enabled

    accel = scenario.actuator.max_accel
    limit = -1.0 if accel is None or not math.isfinite(accel) else float(accel)
    held = scenario.payload.hold_formation and safety_enabled(scenario.controller)
    return {
        "payload_formation_bound": float(formation_error_bound(scenario)),
        "payload_edge_bound": float(edge_error_bound(scenario)) if held else -1.0,
        "payload_max_accel": limit,
    }


def unknown(names: list[str]) -> list[str]:
    """The names among ``names`` that are no parameter of the agent."""
    return [n for n in names if n not in NAMES and n not in ROS_OWN]


def _number(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"parameter {name}: expected a finite number ({NUMBERS[name]}), got {v!r}")
    return float(v)


def _pose(name: str, v: Any) -> tuple[float, float, float]:
    # ROS hands arrays over as array.array
    ok = isinstance(v, Sequence) and not isinstance(v, str) and len(v) == 3
    if ok and all(not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x) for x in v):
        return float(v[0]), float(v[1]), float(v[2])
    raise ValueError(f"parameter {name}: expected [x, y, yaw] (m, m, rad), e.g. [0.05, 0.0, 0.0], got {v!r}")


def _flag(name: str, v: Any) -> bool | None:
    """'' (None: the scenario's), true or false (ROS reads ``true`` as a bool, ``'true'`` as text)."""
    if isinstance(v, bool):
        return v
    text = str(v).strip().lower() if isinstance(v, str) else None
    if text in ("", "true", "false"):
        return None if text == "" else text == "true"
    raise ValueError(f"parameter {name} must be '', 'true' or 'false', got {v!r}")


def _text(name: str, v: Any) -> str:
    if not isinstance(v, str):
        raise ValueError(f"parameter {name}: expected text, got {v!r}")
    return v


def parse(robot: int, get: Callable[[str], Any]) -> tuple[AgentSettings, NodeParams]:
    """The agent's settings and the node's own parameters from ``get(name)`` (the parameter's value).

    Raises:
        ValueError: a value of the wrong kind, or a rate that is not positive, naming the parameter.
    """
    num = {k: _number(k, get(k)) for k in NUMBERS}
    for k in ("watchdog_rate", "status_rate"):
        if num[k] <= 0:
            raise ValueError(f"parameter {k}: expected a rate > 0 Hz, got {num[k]:g}")
    settings = AgentSettings(
        robot=robot,
        centroid=_text("centroid", get("centroid")) or None,
        scan_timeout=num["scan_timeout"],
        odom_timeout=num["odom_timeout"],
        neighbour_timeout=num["neighbour_timeout"],
        prior=_text("prior", get("prior")),
        odom_origin=_pose("odom_origin", get("odom_origin")),
        sample_gain=None if num["sample_gain"] < 0 else num["sample_gain"],
        control_rate=num["control_rate"],
        broadcast_motion=_flag("broadcast_motion", get("broadcast_motion")),
        motion_timeout=num["motion_timeout"],
        link_latency=num["link_latency"],
    )
    node = NodeParams(
        shroud_radius=num["shroud_radius"],
        lidar_mount=_pose("lidar_mount", get("lidar_mount")),
        watchdog_rate=num["watchdog_rate"],
        status_rate=num["status_rate"],
    )
    return settings, node
