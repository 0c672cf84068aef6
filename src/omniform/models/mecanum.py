"""Mecanum inverse kinematics of the Nexus base (SPEC §2)."""

from __future__ import annotations

import numpy as np


def wheel_speeds(
    v_body: np.ndarray, omega: np.ndarray | float = 0.0, wheel_base: float = 0.30, wheel_radius: float = 0.05
) -> np.ndarray:
    """Wheel angular speeds from a body twist.

    ω_FL = (v_x − v_y − (l_x+l_y)ω)/r, ω_FR = (v_x + v_y + (l_x+l_y)ω)/r,
    ω_RL = (v_x + v_y − (l_x+l_y)ω)/r, ω_RR = (v_x − v_y + (l_x+l_y)ω)/r, v_y to the left.

    Args:
        v_body: (..., 2) body-frame velocity (v_x forward, v_y left) in m/s.
        omega: yaw rate in rad/s, broadcastable to ``v_body[..., 0]``.
        wheel_base: l_x + l_y in m.
        wheel_radius: r in m.

    Returns:
        (..., 4) wheel speeds FL, FR, RL, RR in rad/s.
    """
    v = np.asarray(v_body, dtype=np.float64)
    vx = v[..., 0]
    vy = v[..., 1]
    turn = wheel_base * np.asarray(omega, dtype=np.float64)
    return np.stack([vx - vy - turn, vx + vy + turn, vx + vy - turn, vx - vy + turn], axis=-1) / wheel_radius


def body_twist(wheels: np.ndarray, wheel_base: float = 0.30, wheel_radius: float = 0.05) -> np.ndarray:
    """Forward kinematics, the inverse of :func:`wheel_speeds`: (..., 4) rad/s → (..., 3) v_x, v_y, ω."""
    w = np.asarray(wheels, dtype=np.float64) * wheel_radius
    fl, fr, rl, rr = w[..., 0], w[..., 1], w[..., 2], w[..., 3]
    vx = (fl + fr + rl + rr) / 4
    vy = (-fl + fr + rl - rr) / 4
    om = (-fl + fr - rl + rr) / (4 * wheel_base)
    return np.stack([vx, vy, om], axis=-1)
