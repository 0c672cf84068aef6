"""Stepping the MuJoCo model of a scenario: velocity servos, moving obstacles, contacts, odometry.

One ``MjData`` per episode shares the compiled model. A control step of ``sim.dt`` is
``sim.dt / mujoco.timestep`` physics steps; the velocity set-points stay fixed during it (a
zero-order hold, as a real motor controller receives ``cmd_vel``). Moving obstacles are mocap
bodies placed at :meth:`omniform.world.world.World.offsets` of each physics step's time.

A collision is a physical event: a contact between a robot's chassis and an obstacle or another
robot's chassis with penetration (MuJoCo contact distance < 0), found in ``mjData.contact`` after
every physics step. The first one per episode (time, robot, what it hit, where) is kept. The
robot–obstacle contact pairs carry a gap of :data:`~omniform.simulation.mujoco.model.CLEARANCE_RANGE`
(margin 0), so MuJoCo also reports, without forces, every obstacle nearer than that to a chassis:
the least such distance is the body clearance of the episode (chassis to chassis is only reported
on contact, as a collision).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numba import njit

from omniform.simulation.mujoco.model import MujocoScene, build_scene
from omniform.simulation.mujoco.payload import PlateMonitor, rest_pose
from omniform.world.world import World

__all__ = ["Collision", "MujocoPhysics"]


@dataclass(frozen=True)
class Collision:
    """The first physical contact of an episode.

    Attributes:
        time: simulation time of the physics step in s.
        robot: the robot whose chassis touched.
        other: ``"obstacle k"`` or ``"robot j"``.
        position: (x, y) contact point in m.
        depth: penetration in m (> 0).
    """

    time: float
    robot: int
    other: str
    position: tuple[float, float]
    depth: float

    def as_dict(self) -> dict[str, Any]:
        return {"time": round(self.time, 4), "robot": self.robot, "other": self.other,
                "position": [round(self.position[0], 4), round(self.position[1], 4)],
                "depth": round(self.depth, 5)}


@njit(cache=True, nogil=True, error_model="numpy")
def _scan_contacts(
    geom: np.ndarray, dist: np.ndarray, robot_of_geom: np.ndarray, obstacle_of_geom: np.ndarray
) -> tuple[float, int]:
    """(least chassis–obstacle distance, index of the deepest penetrating robot contact or −1) over
    the contacts (``geom`` (ncon, 2), ``dist`` (ncon,))."""
    clear = np.inf
    deepest = 0.0
    hit = -1
    for c in range(dist.shape[0]):
        g1 = geom[c, 0]
        g2 = geom[c, 1]
        r1 = robot_of_geom[g1]
        r2 = robot_of_geom[g2]
        if r1 < 0 and r2 < 0:
            continue
        dc = dist[c]
        if (r1 >= 0 and obstacle_of_geom[g2] >= 0) or (r2 >= 0 and obstacle_of_geom[g1] >= 0):
            clear = min(clear, dc)
        elif r1 < 0 or r2 < 0:
            continue  # a robot against something that is neither an obstacle nor a robot
        if dc < deepest:
            deepest = dc
            hit = c
    return clear, hit


class MujocoPhysics:
    """B episodes of one scenario in MuJoCo.

    Args:
        scenario: a validated scenario (its ``mujoco`` section configures the physics).
        starts: (B, N, 2) start positions in m.
        seeds: (B,) episode seeds (for the odometry noise).
        headings: (B, N) start yaw in rad; zero when omitted.

    Attributes:
        position: (B, N, 2) true positions (m); ``velocity`` (B, N, 2) m/s; ``yaw`` (B, N) rad.
        odom_position, odom_yaw: the odometry the robots read (the true pose plus drift).
        contact: (B,) bool, whether episode b had a collision in the last control step.
        collisions: per episode the first :class:`Collision` or ``None``.
        contact_steps: (B,) physics steps with at least one collision contact.
        payload: the :class:`~omniform.simulation.mujoco.payload.PlateMonitor` of a scenario with a
            payload, else None.
        t: simulation time in s; step_index: control steps taken.
    """

    def __init__(self, scenario: Any, starts: np.ndarray, seeds: Any, headings: np.ndarray | None = None):
        self.scenario = scenario
        self.scene: MujocoScene = build_scene(scenario)
        self.model = self.scene.model
        p0 = np.asarray(starts, dtype=np.float64)
        B, N = p0.shape[:2]
        if self.scene.n_robots != N:
            raise ValueError(f"starts have {N} robots, the scenario {self.scene.n_robots}")
        self.episodes = B
        self.dt = float(scenario.sim.dt)
        self.h = float(scenario.mujoco.timestep)
        self.substeps = round(self.dt / self.h)
        self.world = World.from_obstacles([o.model_dump(by_alias=True) for o in scenario.world.obstacles])
        self._moving = np.flatnonzero(self.scene.mocap >= 0)
        self.datas = [mujoco.MjData(self.model) for _ in range(B)]
        yaw0 = np.zeros((B, N)) if headings is None else np.asarray(headings, dtype=np.float64)
        self.payload: PlateMonitor | None = None
        if getattr(scenario, "payload", None) is not None:
            self.payload = PlateMonitor(scenario, self.model, B)
        for b, d in enumerate(self.datas):
            for i in range(N):
                qx, qy, qw = self.scene.qpos[i]
                d.qpos[qx], d.qpos[qy], d.qpos[qw] = p0[b, i, 0], p0[b, i, 1], yaw0[b, i]
            if self.payload is not None:
                self.payload.place(d, rest_pose(scenario, p0[b]))
        self.t = 0.0
        self._place_obstacles(0.0)
        for d in self.datas:
            mujoco.mj_forward(self.model, d)
        self.step_index = 0
        if self.payload is not None:
            for b, d in enumerate(self.datas):
                self.payload.update(b, 0, d, p0[b])
        self.position = p0.copy()
        self.velocity = np.zeros((B, N, 2))
        self.yaw = yaw0.copy()
        self.contact = np.zeros(B, dtype=bool)
        self.contact_steps = np.zeros(B, dtype=np.int64)
        self.collisions: list[Collision | None] = [None] * B
        # least chassis–obstacle distance seen (m), from the gap contacts (no force until they
        # touch); inf = no obstacle ever within CLEARANCE_RANGE
        self.body_clearance = np.full(B, np.inf)
        odo = scenario.mujoco.odometry
        self._odo = odo if odo.noisy else None
        self.drifts = self._odo is not None  # the odometry differs from the true pose
        self._rng = [np.random.default_rng([int(s), 0x0D0]) for s in np.asarray(seeds).reshape(-1)]
        self.odom_position = self.position.copy()
        self.odom_yaw = self.yaw.copy()
        self._ctrl = np.zeros(self.scene.actuators.shape)
        m, k = self.model, np.arange(3 * N)
        # a payload's free joint comes after the robots' joints
        self._flat = bool(
            m.nu == 3 * N and np.array_equal(self.scene.qpos.ravel(), k)
            and np.array_equal(self.scene.qvel.ravel(), k) and np.array_equal(self.scene.actuators.ravel(), k)
        )

    def _place_obstacles(self, t: float) -> None:
        if self._moving.size == 0:
            return
        off = self.world.offsets(np.array([t]))[0]
        for d in self.datas:
            for k in self._moving:
                m = self.scene.mocap[k]
                d.mocap_pos[m, 0] = self.scene.references[k, 0] + off[k, 0]
                d.mocap_pos[m, 1] = self.scene.references[k, 1] + off[k, 1]

    def step(
        self, v_ref: np.ndarray, w_ref: np.ndarray | None = None, active: np.ndarray | None = None
    ) -> None:
        """Advance every (active) episode by one control step ``sim.dt``.

        Args:
            v_ref: (B, N, 2) velocity set-points of the x/y servos in m/s (world axes).
            w_ref: (B, N) yaw-rate set-points in rad/s; zero (hold the heading) when omitted.
            active: (B,) bool, episodes to advance; all when omitted.
        """
        sc = self.scene
        m = self.model
        self.contact[:] = False
        # the pose before the step only matters to drifting odometry (no copies per step otherwise)
        p_before = self.position.copy() if self._odo is not None else self.position
        yaw_before = self.yaw.copy() if self._odo is not None else self.yaw
        run = range(self.episodes) if active is None else np.flatnonzero(active).tolist()
        ctrl = self._ctrl  # (N, 3): vx, vy, ω set-points of one episode
        # the robots' joints and servos come first, in order (x, y, yaw per robot): then qpos / qvel /
        # ctrl are plain (N, 3) views, no fancy indexing per step
        flat = self._flat
        for b in run:
            ctrl[:, :2] = v_ref[b]
            ctrl[:, 2] = 0.0 if w_ref is None else w_ref[b]
            if flat:
                self.datas[b].ctrl[:] = ctrl.reshape(-1)
            else:
                self.datas[b].ctrl[sc.actuators] = ctrl
        moving = self._moving.size > 0
        step = mujoco.mj_step
        for s in range(self.substeps):
            t_next = self.t + (s + 1) * self.h
            if moving:
                self._place_obstacles(t_next)
            for b in run:
                d = self.datas[b]
                step(m, d)
                if d.ncon:
                    self._contacts(b, d, t_next)
        self.t += self.substeps * self.h
        n = self.position.shape[1]
        for b in run:
            d = self.datas[b]
            q = d.qpos[: 3 * n].reshape(n, 3) if flat else d.qpos[sc.qpos]
            v = d.qvel[: 3 * n].reshape(n, 3) if flat else d.qvel[sc.qvel]
            self.position[b] = q[:, :2]
            self.yaw[b] = q[:, 2]
            self.velocity[b] = v[:, :2]
        self.step_index += 1
        if self.payload is not None:
            for b in run:
                self.payload.update(b, self.step_index, self.datas[b], self.position[b])
        self._odometry(p_before, yaw_before, active)

    def _contacts(self, b: int, d: mujoco.MjData, t: float) -> None:
        sc = self.scene
        con = d.contact
        clear, c = _scan_contacts(con.geom, con.dist, sc.robot_of_geom, sc.obstacle_of_geom)
        self.body_clearance[b] = min(self.body_clearance[b], clear)
        if c < 0:
            return
        self.contact[b] = True
        self.contact_steps[b] += 1
        if self.collisions[b] is None:
            g = con.geom[c]
            rob, obs = sc.robot_of_geom[g], sc.obstacle_of_geom[g]
            first = 0 if rob[0] >= 0 else 1
            other = 1 - first
            what = f"robot {int(rob[other])}" if rob[other] >= 0 else f"obstacle {int(obs[other])}"
            pos = con.pos[c]
            self.collisions[b] = Collision(t, int(rob[first]), what, (float(pos[0]), float(pos[1])),
                                           float(-con.dist[c]))

    def _odometry(self, p_before: np.ndarray, yaw_before: np.ndarray, active: np.ndarray | None) -> None:
        """Dead reckoning from the true motion of this step, with drift (``mujoco.odometry``)."""
        if self._odo is None:
            self.odom_position[:] = self.position
            self.odom_yaw[:] = self.yaw
            return
        o = self._odo
        for b in range(self.episodes):
            if active is not None and not active[b]:
                continue
            rng = self._rng[b]
            dp = self.position[b] - p_before[b]
            dyaw = np.angle(np.exp(1j * (self.yaw[b] - yaw_before[b])))
            dist = np.hypot(dp[:, 0], dp[:, 1])
            # the robot integrates its own displacement with its own (drifted) heading
            err = self.odom_yaw[b] - self.yaw[b]
            c, s = np.cos(err), np.sin(err)
            step = np.stack([c * dp[:, 0] - s * dp[:, 1], s * dp[:, 0] + c * dp[:, 1]], axis=1)
            # random walks: variance grows linearly with the distance (angle) of each step
            step += rng.normal(size=dp.shape) * (o.position_sd * np.sqrt(dist))[:, None]
            self.odom_position[b] += step
            yaw_sd = np.sqrt(o.yaw_sd**2 * np.abs(dyaw) + o.yaw_sd_per_m**2 * dist)
            self.odom_yaw[b] += dyaw + rng.normal(size=dyaw.shape) * yaw_sd
