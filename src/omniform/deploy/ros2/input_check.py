"""What the agent refuses to act on: unusable scans, impossible odometry, malformed broadcasts.

Each check returns a :class:`~omniform.deploy.ros2.agent_settings.Warning_` whose code names the
fault and whose message names the actual cause (and what to check), or None for usable input. The
agent (:mod:`omniform.deploy.ros2.core`) keeps the fault of each input until a usable message of
that input arrives, and stops (braking at the acceleration limit) while one is active:

* ``scan_invalid``: a scan with no ranges, another number of ranges than the lidar has, or a stamp
  that is not finite or older than the last scan's;
* ``blind``: a scan without a single usable return (every range NaN, ±inf, ≤ 0 or outside
  [range_min, range_max]): the lidar sees nothing, so driving on would be driving blind. A robot of
  a formation always sees its teammates' shrouds, so an empty view is a fault, not an open field;
* ``odom_invalid``: odometry with a NaN or infinite value, a coordinate beyond :data:`MAX_COORD`, or
  a stamp older than the last one;
* ``odom_jump``: a pose farther from the last accepted one than the robot can move in the time
  between them (:func:`odom_jump`, :func:`jump_bound`);
* ``neighbour_invalid``: a graph neighbour's ζ that is not finite or beyond :data:`MAX_COORD`, or
  a halt level that is not a whole number ≥ 0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from omniform.deploy.ros2.agent_settings import Warning_

__all__ = ["JUMP_SLACK", "MAX_COORD", "jump_bound", "odom_problem", "scan_problem", "zeta_problem"]

#: m of position (and rad of heading) an odometry message may jump beyond the robot's motion:
#: odometry noise, stamp jitter and the base driver's corrections
JUMP_SLACK = 0.1
#: |coordinate| (m) beyond which odometry is not a robot in a lab (and would overflow the maths)
MAX_COORD = 1.0e5


def scan_problem(ranges: np.ndarray, beams: int, min_range: float, max_range: float) -> Warning_ | None:
    """The fault of a scan of ``ranges`` for a lidar of ``beams`` beams and range limits (m), or None."""
    n = int(ranges.size)
    if n == 0:
        return Warning_(
            "scan_invalid", "the scan has no ranges: stopped; check the lidar driver's configuration"
        )
    if ranges.ndim != 1 or n != beams:
        return Warning_(
            "scan_invalid",
            f"the scan has {n} ranges, the lidar {beams}: stopped; the lidar driver's settings "
            "(angle range, resolution) changed or another lidar publishes on this topic",
        )
    with np.errstate(invalid="ignore"):
        seen = np.isfinite(ranges) & (ranges > 0) & (ranges >= min_range) & (ranges <= max_range)
    if not seen.any():
        kinds = sorted({_kind(float(r)) for r in ranges})
        return Warning_(
            "blind",
            f"the lidar sees nothing (every range is {' or '.join(kinds)}): stopped; check that it "
            "spins and is not covered, and its driver",
        )
    return None


def _kind(r: float) -> str:
    return "NaN" if math.isnan(r) else "inf" if math.isinf(r) else "out of range"


def jump_bound(
    dt: float, max_speed: float, max_accel: float, wheel_base: float, timeout: float
) -> tuple[float, float]:
    """(m, rad): the farthest a robot can move and turn in dt s, with :data:`JUMP_SLACK` and twice the
    top speed (the yaw rate of a mecanum base at top wheel speed is ``max_speed / wheel_base``).

    A robot stops once its odometry is stale for ``timeout`` (and brakes at ``max_accel``), so dt
    counts for at most ``timeout + max_speed / (2 max_accel)``: after a longer gap the robot has
    stood still, and a pose farther away is a reset or a fault, not motion.
    """
    brake = 0.0 if not math.isfinite(max_accel) else max_speed / (2.0 * max_accel)
    t = min(max(dt, 0.0), timeout + brake)
    return JUMP_SLACK + 2.0 * max_speed * t, JUMP_SLACK + 2.0 * (max_speed / wheel_base) * t


def odom_jump(
    old: tuple[float, float, float],
    pose: tuple[float, float, float],
    dt: float,
    actuator: Any,
    wheel_base: float,
    timeout: float,
) -> Warning_ | None:
    """``odom_jump`` if the world pose (x, y, yaw) is farther from the last accepted one ``old``,
    dt s before, than the robot can move (:func:`jump_bound`, with the scenario's ``actuator``
    limits); else None."""
    accel = math.inf if actuator.max_accel is None else float(actuator.max_accel)
    d_max, yaw_max = jump_bound(dt, float(actuator.max_speed), accel, float(wheel_base), timeout)
    d = math.hypot(pose[0] - old[0], pose[1] - old[1])
    dyaw = abs(math.remainder(pose[2] - old[2], 2 * math.pi))
    if d <= d_max and dyaw <= yaw_max:
        return None
    return Warning_(
        "odom_jump",
        f"odometry jumped {d:.2f} m and {math.degrees(dyaw):.0f} deg in {dt:.3f} s (at most "
        f"{d_max:.2f} m, {math.degrees(yaw_max):.0f} deg possible): stopped; if the base driver "
        "reset its odometry, restart the agent with the right odom_origin",
    )


def odom_problem(values: tuple[float, ...], t: float, last_t: float) -> Warning_ | None:
    """The fault of an odometry message (x, y, yaw, vx, vy, wz) at time t after one at ``last_t``,
    or None (the jump is checked by the caller, which knows the pose in the world frame)."""
    names = ("x", "y", "yaw", "vx", "vy", "wz")
    bad = [n for n, v in zip(names, values, strict=True) if not math.isfinite(v)]
    if bad or not math.isfinite(t):
        what = ", ".join(bad) if bad else "stamp"
        return Warning_("odom_invalid", f"odometry {what} is NaN or infinite: stopped; check the base driver")
    if max(abs(values[0]), abs(values[1])) > MAX_COORD:
        return Warning_(
            "odom_invalid",
            f"odometry position ({values[0]:.3g}, {values[1]:.3g}) m is beyond {MAX_COORD:.0e} m: "
            "stopped; check the base driver",
        )
    if t < last_t:
        return Warning_(
            "odom_invalid",
            f"odometry stamped {last_t - t:.3f} s before the previous one: stopped; check the base "
            "driver's clock",
        )
    return None


def zeta_problem(j: int, zx: float, zy: float, t: float, halt: float) -> Warning_ | None:
    """The fault of graph neighbour j's broadcast (ζ_j, heard at time t, and its halt level), or None."""
    finite = all(math.isfinite(v) for v in (zx, zy, t, halt))
    if finite and max(abs(zx), abs(zy)) <= MAX_COORD and halt >= 0 and halt == int(halt):
        return None
    return Warning_(
        "neighbour_invalid",
        f"robot {j} broadcasts an invalid zeta ({zx}, {zy}, halt level {halt}): stopped; check that "
        "robot's agent (its version and its inputs)",
    )
