"""Conversions between omniform's arrays and ROS 2 messages (imports rclpy message packages).

Frames: ``world`` is the scenario's frame (goal, obstacles, formation); ``<ns>/base_link`` is a
robot's body (x forward, y left); ``<ns>/laser`` its lidar (the body frame moved by the lidar mount).
Times are ROS ``builtin_interfaces/Time``; with sim time they count simulated seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, TransformStamped, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan

from omniform.perception import LidarConfig

__all__ = [
    "nanoseconds",
    "odom_message",
    "point",
    "quat_to_yaw",
    "scan_message",
    "seconds",
    "stamp",
    "static_tf_message",
    "tf_message",
    "to_body",
    "twist",
    "vector_stamped",
    "yaw_to_quat",
]


def stamp(t: float) -> Time:
    """A ROS time stamp for ``t`` seconds."""
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=min(round((t - sec) * 1e9), 999_999_999))


def seconds(s: Time) -> float:
    """Seconds of a ROS time stamp."""
    return float(s.sec) + 1e-9 * float(s.nanosec)


def nanoseconds(s: Time) -> int:
    """Nanoseconds of a ROS time stamp (exact: for comparing stamps)."""
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def to_body(v: np.ndarray, yaw: float) -> tuple[float, float]:
    """A world-frame velocity v (2,) in the body frame of a robot heading ``yaw`` (rad): R(−yaw)·v."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * float(v[0]) + s * float(v[1]), -s * float(v[0]) + c * float(v[1])


def yaw_to_quat(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quat_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad) of a quaternion (the rotation about z of its projection)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def scan_message(ranges: np.ndarray, cfg: LidarConfig, t: float, frame: str) -> LaserScan:
    """A ``sensor_msgs/LaserScan`` of one scan of the lidar ``cfg`` (ranges in m, inf = no return)."""
    m = LaserScan()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.angle_min = float(cfg.first_angle)
    m.angle_increment = float(cfg.angle_increment)
    m.angle_max = float(cfg.first_angle + cfg.angle_increment * (cfg.beams - 1))
    m.time_increment = float(cfg.period / cfg.beams)
    m.scan_time = float(cfg.period)
    m.range_min = float(cfg.min_range)
    m.range_max = float(cfg.max_range)
    m.ranges = np.asarray(ranges, dtype=np.float32)
    return m


def odom_message(
    x: float, y: float, yaw: float, vx: float, vy: float, wz: float, t: float, frame: str, child: str
) -> Odometry:
    """A ``nav_msgs/Odometry``: pose in ``frame``, twist (vx, vy, wz) in the body frame ``child``."""
    m = Odometry()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.child_frame_id = child
    m.pose.pose.position.x = float(x)
    m.pose.pose.position.y = float(y)
    q = yaw_to_quat(yaw)
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    m.twist.twist.linear.x = float(vx)
    m.twist.twist.linear.y = float(vy)
    m.twist.twist.angular.z = float(wz)
    return m


def _transform(parent: str, child: str, x: float, y: float, yaw: float, t: float) -> TransformStamped:
    m = TransformStamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = parent
    m.child_frame_id = child
    m.transform.translation.x = float(x)
    m.transform.translation.y = float(y)
    r = m.transform.rotation
    r.x, r.y, r.z, r.w = yaw_to_quat(yaw)
    return m


def tf_message(p: np.ndarray, yaw: np.ndarray, t: float, frames: list[tuple[str, str]]) -> Any:
    """A ``tf2_msgs/TFMessage`` with robot i's pose (``p[i]``, ``yaw[i]``) as ``frames[i]`` =
    (parent, child) at time ``t`` (needs the ``tf2_msgs`` package, see ``tf2_msgs_build``)."""
    from tf2_msgs.msg import TFMessage

    return TFMessage(
        transforms=[_transform(a, b, p[i, 0], p[i, 1], yaw[i], t) for i, (a, b) in enumerate(frames)]
    )


def static_tf_message(frames: list[tuple[str, str, tuple[float, float, float]]], t: float) -> Any:
    """A ``tf2_msgs/TFMessage`` of fixed transforms (parent, child, (x, y, yaw) of the child in the
    parent in m and rad), for ``/tf_static``."""
    from tf2_msgs.msg import TFMessage

    return TFMessage(transforms=[_transform(a, b, *pose, t) for a, b, pose in frames])


def twist(vx: float, vy: float, wz: float = 0.0) -> Twist:
    """A ``geometry_msgs/Twist`` in the body frame (m/s, rad/s)."""
    m = Twist()
    m.linear.x = float(vx)
    m.linear.y = float(vy)
    m.angular.z = float(wz)
    return m


def vector_stamped(x: float, y: float, t: float, frame: str) -> Vector3Stamped:
    """A stamped 2-vector (z = 0), the ``zeta`` broadcast."""
    m = Vector3Stamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    m.vector.x = float(x)
    m.vector.y = float(y)
    return m


def point(x: float, y: float, z: float = 0.0) -> Point:
    return Point(x=float(x), y=float(y), z=float(z))
