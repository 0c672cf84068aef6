"""The payload in MuJoCo: a free rigid box resting on the robots' chassis tops (docs/transport.md).

The box of ``payload.size`` and ``payload.mass`` gets a free joint and starts at rest on the chassis
tops, placed where the 2D check loads it: the least-squares rigid fit of the supporting robots'
start positions onto their places under it (:func:`omniform.simulation.payload.support_pose`).
It touches only the supporting robots' chassis and the floor, through explicit contact pairs with
the payload's friction coefficient μ (sliding; small torsional and rolling friction), so the robots
carry its weight and push it through friction: a team accelerating faster than μ g slides under it.
The lidar does not see it (geom group 2, contact only; the rays see group 1).

:class:`PlateMonitor` measures the same result keys as the 2D check from the simulated state:
``payload_max_offset`` and ``payload_min_margin`` from the box's measured pose (the robots' places in
its frame), ``payload_max_slip`` against the support's rigid fit, ``payload_max_tilt`` from its
orientation, and ``payload_dropped`` once it touches the floor (cause ``floor``) or its centre sinks
:data:`DROP_DEPTH` below where it rested on the robots (cause ``support``: it fell off or tipped over).
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from omniform.config.backend import GROUND_CLEARANCE
from omniform.config.payload import support_robots
from omniform.simulation import payload as PL  # noqa: N812

__all__ = ["DROP_DEPTH", "PlateMonitor", "payload_qpos", "payload_xml", "rest_pose"]

#: How far (m) the payload's centre may sink below its resting height before it counts as dropped:
#: more than a contact's penetration (millimetres), less than a chassis' height.
DROP_DEPTH = 0.05

_RGBA = "0.80 0.62 0.35 0.85"


def rest_pose(scenario: Any, start: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, yaw) of the payload resting on the robots at ``start`` (N, 2): the support's rigid
    fit in the plane, its bottom on the chassis tops."""
    _, idx, q = PL.payload_tables(scenario)
    x, y, yaw = PL.support_pose(np.ascontiguousarray(start, dtype=np.float64), idx, q)
    top = GROUND_CLEARANCE + float(scenario.mujoco.body_size[2])
    return x, y, top + float(scenario.payload.size[2]) / 2, yaw


def payload_qpos(pose: tuple[float, float, float, float]) -> list[float]:
    """The free joint's 7 ``qpos`` values (position, unit quaternion w x y z) of a pose."""
    x, y, z, yaw = pose
    return [x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def payload_xml(scenario: Any, start: np.ndarray) -> tuple[str, str, str]:
    """(body, contact pairs, keyframe qpos text) of the payload for robots starting at ``start``."""
    pl = scenario.payload
    ln, w, h = (float(v) for v in pl.size)
    pose = rest_pose(scenario, start)
    mu = float(pl.friction)
    body = (
        f'<body name="payload" pos="{pose[0]:.9g} {pose[1]:.9g} {pose[2]:.9g}">'
        f'<freejoint name="payload"/>'
        f'<geom name="payload" type="box" size="{ln / 2:.6g} {w / 2:.6g} {h / 2:.6g}" '
        f'mass="{float(pl.mass):.6g}" '
        f'group="2" contype="0" conaffinity="0" rgba="{_RGBA}"/></body>'
    )
    fr = f"{mu:.6g} {mu:.6g} 0.005 0.0001 0.0001"
    pairs = "".join(
        f'<pair geom1="payload" geom2="robot{i}_chassis" condim="3" friction="{fr}"/>'
        for i in support_robots(scenario)
    )
    pairs += f'<pair geom1="payload" geom2="floor" condim="3" friction="{fr}"/>'
    return body, pairs, " ".join(f"{v:.9g}" for v in payload_qpos(pose))


class PlateMonitor:
    """The payload's result keys in B MuJoCo episodes (see the module docstring).

    Args:
        scenario: the scenario (with a ``payload``); model: the compiled model; episodes: B.
    """

    def __init__(self, scenario: Any, model: mujoco.MjModel, episodes: int):
        self.prm, self.idx, self.q = PL.payload_tables(scenario)
        self.dt = float(scenario.sim.dt)
        name = mujoco.mj_name2id
        self.body = name(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
        self.geom = name(model, mujoco.mjtObj.mjOBJ_GEOM, "payload")
        self.floor = name(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        jnt = name(model, mujoco.mjtObj.mjOBJ_JOINT, "payload")
        self.qpos = int(model.jnt_qposadr[jnt])
        self.rest_z = (
            GROUND_CLEARANCE + float(scenario.mujoco.body_size[2]) + float(scenario.payload.size[2]) / 2
        )
        self.state = np.zeros((episodes, PL.STATE_SIZE))
        self.tilt = np.zeros(episodes)

    def place(self, d: mujoco.MjData, pose: tuple[float, float, float, float]) -> None:
        """Put the payload of episode data ``d`` at rest at ``pose`` (before ``mj_forward``)."""
        d.qpos[self.qpos : self.qpos + 7] = payload_qpos(pose)
        d.qvel[:] = 0.0

    def update(self, b: int, step: int, d: mujoco.MjData, p: np.ndarray) -> None:
        """Measure episode b at control step ``step`` from its data ``d`` and robot positions p (N, 2)."""
        st = self.state[b]
        if st[PL.DROPPED] > 0.5:
            return
        if step == 0:
            st[:] = 0.0
            st[PL.MIN_MARGIN] = math.inf
        x, y, z = (float(v) for v in d.xpos[self.body])
        rot = d.xmat[self.body].reshape(3, 3)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        self.tilt[b] = max(self.tilt[b], math.degrees(math.acos(min(1.0, max(-1.0, float(rot[2, 2]))))))
        pc = np.ascontiguousarray(p, dtype=np.float64)
        cx, cy, _ = PL.support_pose(pc, self.idx, self.q)
        st[PL.X], st[PL.Y], st[PL.CX], st[PL.CY], st[PL.TH] = x, y, cx, cy, yaw
        st[PL.MAX_SLIP] = max(st[PL.MAX_SLIP], math.hypot(x - cx, y - cy))
        # the 2D geometry of the measured pose: offsets and margins (its own drop flag is not the
        # physical one: the chassis tops reach beyond the robots' centres)
        geo = st.copy()
        PL.contact_check(step, pc, self.idx, self.q, self.prm[PL.HX], self.prm[PL.HY], x, y, yaw, geo)
        st[PL.MAX_OFF], st[PL.MIN_MARGIN] = geo[PL.MAX_OFF], geo[PL.MIN_MARGIN]
        cause = PL.CAUSE_NONE
        if self._on_floor(d):
            cause = PL.CAUSE_FLOOR
        elif z < self.rest_z - DROP_DEPTH:
            cause = PL.CAUSE_SUPPORT
        if cause != PL.CAUSE_NONE:
            st[PL.DROPPED], st[PL.DROP_STEP], st[PL.CAUSE] = 1.0, step, cause

    def _on_floor(self, d: mujoco.MjData) -> bool:
        con = d.contact
        for c in range(d.ncon):
            g1, g2 = int(con.geom[c, 0]), int(con.geom[c, 1])
            if {g1, g2} == {self.geom, self.floor} and con.dist[c] <= 0.0:
                return True
        return False

    def episode_extras(self, b: int) -> dict[str, Any]:
        """The payload keys of episode b (``simulation.payload.payload_summary``, tilt measured)."""
        out = PL.payload_summary(self.state[b], self.dt)
        out["payload_max_tilt"] = float(self.tilt[b])
        return out
