"""The MuJoCo plant (``core.parts.Plant``, ``backend: mujoco``) for the episode stepper.

The controller's command u (B, N, 2) first goes through the Nexus velocity profile (thesis §4.2.2,
:func:`omniform.models.actuator.actuate`: deadzone, minimum speed, S-curve, saturation and the
acceleration limit), as on the robot's own motor controller; the result is the set-point of the
chassis' force-limited velocity servos, and MuJoCo integrates the rigid bodies with contacts. The
heading is held by a yaw-rate servo at the commanded ω (zero for the reactive law).

The plant and the MuJoCo lidar sensing of one run share one :class:`MujocoPhysics`
(:func:`physics_for`), because the sensing must cast its rays in the very world the plant moves.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.core.types import Odometry
from omniform.models.actuator import actuate
from omniform.simulation.mujoco.physics import MujocoPhysics

__all__ = ["MujocoPlant", "physics_for"]

_SHARED: dict[int, tuple[weakref.ref, MujocoPhysics]] = {}


def physics_for(setup: Any) -> MujocoPhysics:
    """The one :class:`MujocoPhysics` of a stepped run (``setup``: a ``core.types.Setup``), made on
    first use; one that has stepped already belongs to an earlier run of the same setup (a second
    ``run_stepped``, an ``EpisodeStepper.reset``), which starts from the starts again."""
    key = id(setup)
    hit = _SHARED.get(key)
    if hit is not None and hit[0]() is setup and hit[1].t == 0.0:
        return hit[1]
    for k in [k for k, (ref, _) in _SHARED.items() if ref() is None]:
        del _SHARED[k]
    phys = MujocoPhysics(setup.scenario, setup.starts, setup.seeds)
    _SHARED[key] = (weakref.ref(setup), phys)
    return phys


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _profile(u: np.ndarray, v: np.ndarray, active: np.ndarray, prm: np.ndarray) -> None:
    """v ← the velocity profile of command u given the previous set-point v, in place (B, N, 2)."""
    dt = prm[P.DT]
    act_on = prm[P.ACT_ENABLED] > 0.5
    for b in prange(u.shape[0]):
        if not active[b]:
            continue
        for i in range(u.shape[1]):
            v[b, i, 0], v[b, i, 1] = actuate(
                u[b, i, 0], u[b, i, 1], v[b, i, 0], v[b, i, 1], dt, act_on, prm[P.DEADZONE],
                prm[P.MIN_SPEED], prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
            )


class MujocoPlant:
    """Rigid Nexus bodies in MuJoCo driven through the velocity profile.

    Attributes (updated by :meth:`step`): ``position`` (B, N, 2) m, ``velocity`` (B, N, 2) m/s and
    ``yaw`` (B, N) rad wrapped to [−π, π), all of the simulated bodies; ``contact`` (B,) bool, a
    physical collision during the last step; ``setpoint`` (B, N, 2) the servo set-points in m/s.
    """

    def __init__(self, setup: Any):
        self.physics = physics_for(setup)
        self.params = np.ascontiguousarray(setup.compiled.params)
        ph = self.physics
        self.position = ph.position
        self.velocity = ph.velocity
        self.yaw = np.zeros_like(ph.yaw)
        self.contact: np.ndarray | None = ph.contact
        self.setpoint = np.zeros_like(ph.position)
        self._odom_yaw = np.zeros_like(ph.yaw)
        self._odom = Odometry(ph.odom_position, ph.velocity, self._odom_yaw)
        #: the payload is a simulated body here: the stepper runs no kinematic check of its own
        self.carries_payload = ph.payload is not None

    def step(self, step: int, u: np.ndarray, omega: np.ndarray, active: np.ndarray) -> None:
        act = np.ascontiguousarray(active, dtype=np.bool_)
        _profile(np.ascontiguousarray(u, dtype=np.float64), self.setpoint, act, self.params)
        ph = self.physics
        ph.step(self.setpoint, omega, act)
        self.yaw[:] = (ph.yaw + math.pi) % (2.0 * math.pi) - math.pi
        if ph.drifts:
            self._odom_yaw[:] = (ph.odom_yaw + math.pi) % (2.0 * math.pi) - math.pi
        else:  # without drift the odometry is the true pose (ph.odom_yaw is ph.yaw)
            self._odom_yaw[:] = self.yaw

    def odometry(self) -> Any:
        """The robots' own :class:`~omniform.core.types.Odometry`: dead reckoning of the
        simulated motion with the drift of ``mujoco.odometry`` (the true pose without drift)."""
        return self._odom

    def episode_extras(self, b: int) -> dict[str, Any]:
        ph = self.physics
        c = ph.collisions[b]
        clear = float(ph.body_clearance[b])
        out = {
            "backend": "mujoco",
            "contact": None if c is None else c.as_dict(),
            "contact_time_s": round(float(ph.contact_steps[b]) * ph.h, 4),
            "body_clearance": round(clear, 4) if np.isfinite(clear) else None,
        }
        if ph.payload is not None:
            out.update(ph.payload.episode_extras(b))
        return out
