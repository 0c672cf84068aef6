"""The bridge's simulation, free of ROS: one episode on the episode stepper, driven by the agents.

The ROS 2 bridge node (:mod:`omniform.deploy.ros2.bridge_node`) owns one :class:`BridgeSim`: an
:class:`~omniform.simulation.stepper.EpisodeStepper` of one episode (B = 1) whose parts are

* **sensing** — :class:`ScanSource`: the scenario's ``sensing.lidar`` (beams, field of view, range
  limits, rate, noise, dropouts, mount, shroud) exactly as the engines simulate it, through their
  ``lidar`` sensing part (or the backend's own form of it, ``mujoco-lidar``, which casts its rays
  in the physics world), with the engines' noise seeds. Only the raw ranges are kept: the agents
  perceive their scans themselves;
* **controller** — :class:`HeldCommands`: no control law, but the robots' base drivers. Each
  robot's latest ``cmd_vel`` (body frame) counts as zero once older than ``cmd_timeout`` (a base
  driver's safety timeout when its controller dies) and is turned into the world frame by the
  body's true heading; from a robot's ``comms.failures`` time on its commands are ignored (it is
  dead: zero, so its plant brakes it and it stays, an obstacle). It also keeps the progress along
  the centroid reference that the scorer needs for a waypoint goal (the agents keep their own
  references);
* **plant** — the registry's plant of the scenario's ``backend`` (``batch``: the 2D kinematic
  model with the actuator profile of thesis §4.2.2; ``mujoco``: rigid bodies).

Scores are the engines' (:mod:`omniform.simulation.scoring`, SPEC §5), and the result is the
engines' :class:`~omniform.simulation.engine.EpisodeResult`, with the robots that collided added.
Tests drive a :class:`BridgeSim` directly with :meth:`BridgeSim.set_command` and :meth:`BridgeSim.step`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numba
import numpy as np

from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.dwa.path import goal_progress
from omniform.control.reference import advance_reference, path_point
from omniform.core.registry import make_part, names
from omniform.core.types import (
    ST_COLLISION,
    ST_RUNNING,
    ST_SUCCESS,
    STATUS_NAMES,
    Observation,
    Odometry,
    Setup,
)
from omniform.perception import LidarConfig
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.compile import compile_scenario
from omniform.simulation.engine import EpisodeResult, _episode_result
from omniform.simulation.starts import draw_starts, episode_seed
from omniform.simulation.stepper import EpisodeStepper
from omniform.world.geometry import KIND_SEGMENT, segments_cross

__all__ = ["BridgeSim", "HeldCommands", "ScanSource"]


@contextmanager
def _one_thread() -> Iterator[None]:
    """numba's parallel regions on one thread meanwhile: one episode's step is far shorter than a
    parallel launch (7 ms per step with 2 threads against 1.2 ms with one on a loaded 2-core
    machine); ``simulation.runner.run_stepped`` does the same."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)


class HeldCommands:
    """The bridge's controller part (``core.parts.Controller``): the agents' latest commands.

    Args:
        setup: the episode's :class:`~omniform.core.types.Setup` (B = 1).
        cmd_timeout: a command older than this (s, sim time) counts as zero; default 0.5.

    Attributes:
        cmd: (N, 3) each robot's latest body-frame command (vx, vy in m/s, wz in rad/s).
        cmd_time: (N,) sim time (s) each was received; −inf: never.
        fail_step: (N,) the step from which each robot is dead (``comms.failures``; its commands
            are ignored from then on).
        u: (1, N, 2) the world-frame velocity commands of the last step (m/s).
        omega: (1, N) the yaw rates applied in the last step (rad/s).
        ref_s: (1, N) the scorer's progress along the centroid reference (m), the same for every
            robot: the look-ahead rule of the reactive law (``control.reference.advance_reference``)
            on the true centroid, or for ``controller.type: dwa`` the centroid's nearest point
            ahead on the goal polyline (``goal_progress``, as the stepped engine scores a DWA,
            which drives at its own speed, not the reference's).
        zeta: (1, N, 2) zeros (the agents' ζ are theirs); abort: (1,) zeros.
    """

    def __init__(self, setup: Setup, cmd_timeout: float = 0.5):
        if not cmd_timeout > 0:
            raise ValueError(f"cmd_timeout must be > 0 s, got {cmd_timeout}")
        n = setup.robots
        self.compiled = setup.compiled
        self.dt = float(self.compiled.params[P.DT])
        self.cmd_timeout = float(cmd_timeout)
        self.follow_goal = setup.scenario.controller.type == "dwa"
        self.tolerance = float(setup.scenario.goal.tolerance)
        self.cmd = np.zeros((n, 3))
        self.cmd_time = np.full(n, -np.inf)
        self.fail_step = self.compiled.links.fail_step
        self.u = np.zeros((1, n, 2))
        self.omega = np.zeros((1, n))
        self.ref_s = np.zeros((1, n))
        self.zeta = np.zeros((1, n, 2))
        self.abort = np.zeros(1, dtype=np.int64)

    def set(self, robot: int, vx: float, vy: float, wz: float, t: float) -> None:
        """Robot ``robot``'s ``cmd_vel`` (body frame), received at sim time t (s)."""
        self.cmd[robot] = (vx, vy, wz)
        self.cmd_time[robot] = t

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u (1, N, 2), ω (1, N)) for step k: the held commands, zero where stale, rotated from the
        body frame by ``odom.yaw`` (the bridge passes the true pose: a base driver turns its command
        by the body's real heading); ``centroid`` (1, 2) is the true centroid, for the reference."""
        t = step * self.dt
        fresh = (t - self.cmd_time <= self.cmd_timeout) & (step < self.fail_step)
        body = np.where(fresh[:, None], self.cmd, 0.0)
        c, s = np.cos(odom.yaw[0]), np.sin(odom.yaw[0])
        self.u[0, :, 0] = c * body[:, 0] - s * body[:, 1]
        self.u[0, :, 1] = s * body[:, 0] + c * body[:, 1]
        self.omega[0] = body[:, 2]
        self._advance_reference(float(centroid[0, 0]), float(centroid[0, 1]))
        return self.u, self.omega

    def _advance_reference(self, cx: float, cy: float) -> None:
        c = self.compiled
        s = float(self.ref_s[0, 0])
        if self.follow_goal:
            if len(c.ref_cum) > 1:
                self.ref_s[0] = goal_progress(
                    c.ref_path, c.ref_cum, cx, cy, s, self.tolerance, float(c.params[P.WAYPOINT_RADIUS])
                )
            return
        rx, ry = path_point(c.ref_path, c.ref_cum, s)
        self.ref_s[0] = advance_reference(s, cx - rx, cy - ry, float(c.ref_cum[-1]), c.params)

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}


class ScanSource:
    """The bridge's sensing part (``core.parts.Sensing``): every robot's raw lidar ranges.

    Holds the engines' lidar sensing part for the scenario (``lidar``, or ``<backend>-lidar`` where
    the backend registered one), whose configuration (``sensing.lidar``), ray caster and noise
    seeds it uses; its perception is not run (the agents run their own on the published scans).

    Args:
        setup: the episode's setup (B = 1).

    Attributes:
        cfg: the :class:`~omniform.perception.LidarConfig` of ``sensing.lidar``.
        ranges: (N, beams) the latest scan of every robot (m, inf = no return), in its lidar frame.
        scanned: whether the last :meth:`observe` took a scan (at the lidar's rate, from t = 0).
    """

    def __init__(self, setup: Setup):
        name = f"{setup.scenario.backend}-lidar"
        self.lidar = make_part("sensing", name if name in names("sensing") else "lidar", setup)
        self.cfg: LidarConfig = self.lidar.cfg
        self.ranges = np.full((setup.robots, self.cfg.beams), np.inf)
        self.scanned = False
        self._next = 0.0
        self._idx = np.zeros(1, dtype=np.int64)
        self._obs = Observation.empty(1, setup.robots, 1, 1, 1)

    def observe(self, truth: Any) -> Observation:
        """Scan when one is due (the observation itself is empty: the bridge's controller part
        needs none)."""
        self.scanned = truth.t >= self._next - 1e-9
        if self.scanned:
            # the part's own caster (the hook the MuJoCo form overrides); its scan counter is the
            # noise stream's step, so it advances once per scan as in the engines
            self.ranges[:] = self.lidar._cast(truth, self._idx)[0]
            self.lidar.n_scans += 1
            while self._next <= truth.t + 1e-9:
                self._next += self.cfg.period
        return self._obs

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}


class BridgeSim:
    """One episode of ``scenario`` stepped at ``sim.dt`` under the agents' commands.

    The start is drawn as the engines draw episode 0 of seed ``sim.seed`` (start noise, redraws),
    and the lidar noise follows the engines' seeds, so a bridge run and ``omniform run`` of the same
    scenario start alike.

    Args:
        scenario: a validated scenario.
        cmd_timeout: s after which a robot's last command counts as zero (:class:`HeldCommands`).

    Raises:
        ValueError: the scenario cannot be compiled (e.g. a planned goal with no path), or its
            backend is not registered.
    """

    def __init__(self, scenario: Scenario, cmd_timeout: float = 0.5):
        s = scenario
        c = compile_scenario(s)
        self.scenario = s
        self.seed = episode_seed(int(s.sim.seed), 0)
        starts, redraws = draw_starts(
            c.start,
            float(s.robots.start_noise_sd),
            float(s.robots.radius),
            c.world,
            c.offsets[0],
            [self.seed],
            int(s.robots.max_start_redraws),
        )
        self.redraws = int(redraws[0])
        self.setup = Setup(s, c, starts, [self.seed])
        self.commands = HeldCommands(self.setup, cmd_timeout)
        self.scans = ScanSource(self.setup)
        self.stepper = EpisodeStepper(self.setup, self.scans, self.commands, str(s.backend))
        self.n = s.n_robots
        self.dt = float(s.sim.dt)
        self.radius = float(s.robots.radius)
        self.edges = s.formation.edge_array()
        self.goal_path = np.asarray(s.goal.points, dtype=np.float64).reshape(-1, 2)
        self.collided: list[int] = []
        self._p_old = self.position.copy()
        self._obs = Observation.empty(1, self.n, 1, 1, 1)

    def warm_up(self) -> None:
        """Load (or compile) every compiled function a step runs, on a throwaway copy of the episode,
        so that the first steps of the run take as long as the later ones (in real time the bridge
        would otherwise start behind the clock)."""
        BridgeSim(self.scenario, self.commands.cmd_timeout).step()

    # --- state ---------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self.stepper.t

    @property
    def step_index(self) -> int:
        return self.stepper.step_index

    @property
    def done(self) -> bool:
        """The episode ended (an outcome) or reached ``sim.t_max``."""
        return self.stepper.done

    @property
    def status(self) -> str:
        """``running``, ``success`` or the failure cause so far (SPEC §4)."""
        code = int(self.stepper.score[0, S.M_STATUS])
        if code == ST_RUNNING:
            return "running"
        return "success" if code == ST_SUCCESS else str(STATUS_NAMES[code])

    @property
    def position(self) -> np.ndarray:
        """(N, 2) true positions (m)."""
        return self.stepper.plant.position[0]

    @property
    def velocity(self) -> np.ndarray:
        """(N, 2) true world-frame velocities (m/s)."""
        return self.stepper.plant.velocity[0]

    @property
    def yaw(self) -> np.ndarray:
        """(N,) true headings (rad)."""
        return self.stepper.plant.yaw[0]

    @property
    def world(self) -> Any:
        """The obstacles (:class:`omniform.world.world.World`)."""
        return self.setup.compiled.world

    @property
    def lidar(self) -> LidarConfig:
        """The simulated lidar (the scenario's ``sensing.lidar``)."""
        return self.scans.cfg

    def obstacle_offsets(self) -> np.ndarray:
        """(K, 2) displacement of every obstacle now (m)."""
        return self.setup.compiled.offsets[self.step_index]

    def odometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What each robot's base driver reports: position (N, 2), world velocity (N, 2), heading
        (N,) and yaw rate (N,): the plant's own dead reckoning if it has one (``mujoco.odometry``),
        else the true pose."""
        o = self.stepper.odometry()
        return o.position[0], o.velocity[0], o.yaw[0], self.commands.omega[0]

    # --- stepping ------------------------------------------------------------------------------

    def set_command(self, robot: int, vx: float, vy: float, wz: float, t: float | None = None) -> None:
        """Robot ``robot``'s latest ``cmd_vel`` (body frame, m/s and rad/s), received at sim time t
        (default now)."""
        self.commands.set(robot, vx, vy, wz, self.t if t is None else t)

    def observe(self) -> bool:
        """Sense the current state; True when a scan was taken (then in ``scans.ranges``)."""
        with _one_thread():
            _, self._obs = self.stepper.observe()
        return self.scans.scanned

    def act(self) -> None:
        """Apply the held commands for one step ``sim.dt`` and score the new state."""
        if self.done:
            return
        st = self.stepper
        truth = st.truth()
        pose = Odometry(truth.position, truth.velocity, truth.yaw)
        cen = truth.position.mean(axis=1)
        u, omega = self.commands.command(st.step_index, pose, self._obs, cen, st.active)
        self._p_old[:] = self.position
        with _one_thread():
            st.act(u, omega, self.commands.abort)
        if not self.collided and st.score[0, S.M_STATUS] == ST_COLLISION:
            self.collided = self._collided()

    def step(self) -> bool:
        """:meth:`observe` then :meth:`act`; returns whether a scan was taken before the step."""
        scanned = self.observe()
        self.act()
        return scanned

    def _collided(self) -> list[int]:
        """The robots in collision now by the scorer's rules (body disc on an obstacle boundary, a
        wall crossed in the last step, two bodies overlapping); empty where only the plant's own
        contact detection saw it."""
        truth = self.stepper.truth()
        p = self.position
        w = self.world
        hit: set[int] = set()
        if w.n_obstacles:
            clear = truth.closest[0, :, : w.n_obstacles, 2] - self.radius
            hit.update(int(i) for i in np.flatnonzero((clear < 0).any(axis=1)))
            off = self.obstacle_offsets()
            for k in np.flatnonzero(w.kinds == KIND_SEGMENT):
                x0, y0, x1, y1 = w.segments[w.seg_range[k, 0]] + np.tile(off[k], 2)
                for i in range(self.n):
                    a, b = self._p_old[i], p[i]
                    if segments_cross(a[0], a[1], b[0], b[1], x0, y0, x1, y1):
                        hit.add(i)
        if self.radius > 0:
            close = truth.distances[0] < 2 * self.radius
            hit.update(int(i) for i, j in zip(*np.nonzero(close), strict=True) if i != j)
        return sorted(hit)

    def result(self, interrupted: bool = False) -> EpisodeResult:
        """The episode's SPEC §4 result by the engines' scorer (an episode still running is closed as
        ``timeout`` or ``formation``, or ``interrupted`` when the run was stopped early), with
        ``collided_robots`` and the parts' extras."""
        running = bool(self.stepper.active[0]) and not self.done
        out = self.stepper.result()
        c = self.setup.compiled
        res = _episode_result(
            0,
            self.seed,
            out.score[0],
            out.path_len[0],
            out.dist_err[0],
            self.redraws,
            c.world.n_obstacles > 0,
            {**out.extras[0], "collided_robots": list(self.collided)},
            len(c.goal_path),
            float(c.params[P.WAYPOINT_RADIUS]),
        )
        return dataclasses.replace(res, failure="interrupted") if interrupted and running else res
