"""``backend: batch``: the 2D kinematic plant, p' = v with v from the Nexus velocity profile
(thesis §4.2.2, :func:`omniform.models.actuator.actuate`), explicit Euler; heading integrates ω."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.core.types import Setup
from omniform.models.actuator import actuate


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def kinematic_step(
    u: np.ndarray,
    omega: np.ndarray,
    v: np.ndarray,
    p: np.ndarray,
    yaw: np.ndarray,
    active: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Actuator model and explicit Euler, in place.

    Args:
        u: (B, N, 2) commands; omega: (B, N) yaw-rate commands (rad/s, not shaped).
        v: (B, N, 2) applied velocities; p: (B, N, 2) positions; yaw: (B, N), updated.
        active: (B,) bool.
    """
    dt = prm[P.DT]
    act_on = prm[P.ACT_ENABLED] > 0.5
    for b in prange(p.shape[0]):
        if not active[b]:
            continue
        for i in range(p.shape[1]):
            v[b, i, 0], v[b, i, 1] = actuate(
                u[b, i, 0], u[b, i, 1], v[b, i, 0], v[b, i, 1], dt, act_on, prm[P.DEADZONE], prm[P.MIN_SPEED],
                prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
            )
            p[b, i, 0] += v[b, i, 0] * dt
            p[b, i, 1] += v[b, i, 1] * dt
            a = yaw[b, i] + omega[b, i] * dt
            yaw[b, i] = (a + math.pi) % (2.0 * math.pi) - math.pi


class KinematicPlant:
    """The ``batch`` plant (``core.parts.Plant``)."""

    def __init__(self, setup: Setup):
        self.params = setup.compiled.params
        self.position = setup.starts.astype(np.float64, copy=True)
        self.velocity = np.zeros_like(self.position)
        self.yaw = np.zeros(self.position.shape[:2])
        self.contact: np.ndarray | None = None

    def step(self, step: int, u: np.ndarray, omega: np.ndarray, active: np.ndarray) -> None:
        kinematic_step(u, omega, self.velocity, self.position, self.yaw, active, self.params)

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}
