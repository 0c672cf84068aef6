"""What the agent node reads from and writes into messages, and its per-scan timing (free of rclpy's
node API: plain functions of the message objects)."""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from omniform.deploy.ros2.motion import MOTION_FIELDS
from omniform.deploy.ros2.team_view import DEAD_FIELDS
from omniform.perception import LidarConfig

__all__ = ["ScanTimer", "dead_message", "lidar_from_scan", "motion_message", "rows_message", "summary_ms"]

#: per-scan figures kept for the statistics (the newest ones)
KEEP = 2000


def lidar_from_scan(m: Any, shroud_radius: float, mount: tuple[float, float, float]) -> LidarConfig:
    """The :class:`LidarConfig` a ``LaserScan`` describes (beams, angles, limits, rate), with the
    other robots' shroud radius (m) and the lidar's mount (x, y, yaw in ``base_link``)."""
    beams = len(m.ranges)
    if beams < 1 or m.angle_increment <= 0:
        raise ValueError(f"unusable LaserScan: {beams} ranges, angle_increment {m.angle_increment}")
    fov = abs(m.angle_increment) * beams
    if abs(fov - 2 * math.pi) < 1e-4 or fov > 2 * math.pi:
        fov = 2 * math.pi  # a full circle whose float32 increment does not add up to 2π exactly
    rate = 1.0 / m.scan_time if m.scan_time > 0 else 5.5
    return LidarConfig(
        beams=beams,
        fov=fov,
        min_range=max(float(m.range_min), 0.0),
        max_range=float(m.range_max),
        rate_hz=rate,
        noise_sd_rel=0.0,
        dropout=0.0,
        shroud_radius=shroud_radius,
        mount_offset=(mount[0], mount[1]),
        mount_yaw=mount[2],
        angle_min=float(m.angle_min),
    )


def motion_message(rows: np.ndarray) -> Float64MultiArray:
    """The ``motion`` broadcast of rows (R, 7) (``motion.MOTION_FIELDS``), dims ``robot`` × ``field``."""
    return rows_message(rows, len(MOTION_FIELDS))


def dead_message(rows: np.ndarray) -> Float64MultiArray:
    """The ``dead`` broadcast of rows (D, 3) (``team_view.DEAD_FIELDS``), dims ``robot`` × ``field``."""
    return rows_message(rows, len(DEAD_FIELDS))


def rows_message(rows: np.ndarray, width: int) -> Float64MultiArray:
    """Rows (R, width) as a Float64MultiArray with dims ``robot`` × ``field``."""
    m = Float64MultiArray()
    m.layout.dim = [
        MultiArrayDimension(label="robot", size=rows.shape[0], stride=rows.size),
        MultiArrayDimension(label="field", size=width, stride=width),
    ]
    m.data = rows.ravel().tolist()
    return m


def summary_ms(ms: np.ndarray, digits: int | None = None) -> dict[str, Any] | None:
    """Median, p95, max and count of per-scan figures in ms (None without samples)."""
    if not ms.size:
        return None
    d = {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}
    if digits is not None:
        d = {k: round(v, digits) for k, v in d.items()}
    return {**d, "samples": int(ms.size)}


class ScanTimer:
    """Per-scan wall and CPU times (s): ``latency`` (callback entry to ``cmd_vel`` published,
    including a wait for the scan's odometry), ``compute`` (the same less that wait) and ``cpu``
    (``time.process_time``, which also counts the middleware's threads meanwhile)."""

    def __init__(self) -> None:
        self.latency: deque[float] = deque(maxlen=KEEP)
        self.compute: deque[float] = deque(maxlen=KEEP)
        self.cpu: deque[float] = deque(maxlen=KEEP)
        self.first_ms: float | None = None

    def record(self, t0: float, w0: float, c0: float, w_spent: float, c_spent: float) -> None:
        """A scan answered now: it arrived at wall time t0, its answer started at w0 (wall) and c0
        (CPU), and its arrival callback spent w_spent wall and c_spent CPU seconds before."""
        w1 = time.perf_counter()
        self.latency.append(w1 - t0)
        self.compute.append(w1 - w0 + w_spent)
        self.cpu.append(time.process_time() - c0 + c_spent)
        if self.first_ms is None:
            self.first_ms = self.latency[-1] * 1e3

    def figures(self, digits: int | None = None) -> dict[str, Any]:
        """``latency_ms``, ``compute_ms``, ``cpu_ms`` (:func:`summary_ms`)."""
        return {
            "latency_ms": summary_ms(np.asarray(self.latency) * 1e3, digits),
            "compute_ms": summary_ms(np.asarray(self.compute) * 1e3, digits),
            "cpu_ms": summary_ms(np.asarray(self.cpu) * 1e3, digits),
        }
