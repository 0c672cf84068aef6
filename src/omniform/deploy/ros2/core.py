"""One robot's agent, free of ROS: scan + odometry + neighbours' broadcasts → velocity command and status.

The ROS 2 node (:mod:`omniform.deploy.ros2.agent_node`) feeds an :class:`AgentCore` with what arrives on
its topics and publishes what it returns; tests drive it directly. Per scan it runs the simulators'
compiled perception (:class:`omniform.perception.fast_scan.ScanPerception`, the single-scan entry of
the batched kernel; ``perception="reference"`` runs the pure-numpy library
:func:`omniform.perception.pipeline.perceive` with a
:class:`~omniform.perception.neighbours.NeighbourTracker` instead, with the same results), tracking
every other robot's identity, and the shared reactive law
(:class:`omniform.control.reactive.agent.ReactiveAgent`, eq. 3.2–3.11, the same compiled code as the batch
engines), from local information only: the robot's own odometry, its scan, and its graph
neighbours' broadcasts: ζ_j, the relayed odometry (below) and, with the ``consensus`` centroid,
their centroid estimates. There is no master: the centroid source is ``local`` (own position plus
the desired offset to the formation's centre) or ``consensus``.

Timing: a command is computed at every scan (:meth:`AgentCore.on_scan`) and, between scans, at
``control_rate`` (:meth:`AgentCore.on_tick`, 50 Hz by default) from the last scan moved by the
odometry since it, as ``sensing.mode: lidar`` does in the simulators: the obstacle points and the
neighbours by the robot's own displacement, and each teammate by the displacement its own odometry
reports. That report travels as a *motion broadcast* (:meth:`AgentCore.motion_rows`): every robot
publishes its odometry pose and velocity together with the newest rows it heard from its graph
neighbours, so a teammate's odometry reaches every robot hop by hop over the formation graph — no
robot listens to anyone but its graph neighbours — and also lets the trackers predict a teammate
hidden behind an obstacle. Between commands the controller's states (ζ, γ, ρ, the reference
progress, the consensus correction) are integrated in sub-steps of the scenario's ``sim.dt`` with
the last observation held, so the diffusion ζ' = c_ζ Σ w_ij (ζ_j − ζ_i) + u_α stays stable where a
single Euler step of a scan period would not (c_ζ·T·λ_max(L) ≫ 2). The formation gain is bounded
for the period at which the neighbours' positions reach it (:func:`formation_gain`): the control
period with the motion broadcast, the scan period without it (``broadcast_motion`` off, or
``control_rate`` 0: a command per scan, held).

Safety (thesis §2.10): the command is zero, with a warning, when the last scan or odometry is older
than its timeout, or when a graph neighbour's broadcast has not been heard for
``neighbour_timeout`` (``neighbour_lost``: the neighbour's process or link died; a formation that
goes on without it is not the formation that was planned). A stopped robot says so in its broadcast
(its halt level), and every robot that hears a halted neighbour stops too (``neighbour_halted``),
so the whole formation stands still rather than driving into its stopped members. ``stalled`` (no
progress toward the goal for ``success.stall_time``) and ``unreachable`` (the robot's goal slot lies
inside an obstacle its lidar sees) are warnings only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.control.gains import LoopTiming
from omniform.control.reference import cumulative_length
from omniform.core.parts import RobotLaw
from omniform.core.registry import make_robot_law
from omniform.core.types import RobotObservation as AgentObservation
from omniform.deploy.ros2.sampled import graph_diameter
from omniform.formation.graph import neighbour_table
from omniform.perception.fast_scan import ScanPerception, compile_scan_perception
from omniform.perception.lidar import LidarConfig
from omniform.perception.neighbours import NeighbourState, NeighbourTracker
from omniform.perception.pipeline import Perception, perceive

__all__ = [
    "MOTION_FIELDS",
    "AgentCore",
    "AgentSettings",
    "Warning_",
    "check_scenario",
    "graph_diameter",
]

CENTROIDS = ("local", "consensus")
#: the columns of a motion broadcast row (:meth:`AgentCore.motion_rows`)
MOTION_FIELDS = ("robot", "t", "x", "y", "yaw", "vx", "vy")
# settings that are times or rates, checked at construction
PERIODS = (
    "control_rate", "link_latency", "motion_timeout", "scan_timeout", "odom_timeout", "neighbour_timeout"
)
NON_NEGATIVE = ("control_rate", "link_latency")
PERCEPTIONS = ("fast", "reference")


@dataclass(frozen=True)
class AgentSettings:
    """Settings of one agent (ROS parameters of the same names override them).

    Attributes:
        robot: index i of the robot in the scenario.
        centroid: ``local`` or ``consensus`` (no master); default the scenario's
            ``controller.centroid`` when it is one of them, else ``local``.
        scan_timeout: s without a scan before the robot stops; default 0.6 (≈ 3 periods at 5.5 Hz).
        odom_timeout: s without odometry before the robot stops; default 0.25.
        neighbour_timeout: s without a graph neighbour's ζ before ``neighbour_lost``; default 1.0.
        prior: ``start`` (the neighbours are expected where the scenario's ``robots.start`` puts them)
            or ``formation`` (at the desired offsets): the tracker's initial predictions.
        lidar: the lidar geometry (beams, angles, range limits, shroud radius of the others).
        odom_origin: (x, y, yaw) of the odometry frame in the scenario's world frame; zero when the
            odometry is already in the world frame (the bridge), a robot's start pose on hardware.
        sample_gain: κ of the sampled-data limit on the formation gain, c_f ≤ κ / (2 T d_i) with T
            :attr:`AgentCore.loop_period` and d_i = Σ_j w_ij (0 = no limit); default None: the
            scenario's ``controller.fixes.sampled_gain`` (``control.gains.formation_gain``).
        perception: ``fast`` (compiled, default: ≈ 0.1 ms per scan) or ``reference`` (the pure-numpy
            library, milliseconds per scan); both give the same neighbours and obstacles.
        control_rate: Hz at which the command is recomputed between scans (:meth:`AgentCore.on_tick`)
            from the last scan moved by odometry: the robot's own, and with ``broadcast_motion`` the
            displacement its teammates broadcast (as ``sensing.mode: lidar`` in the simulators);
            default 50. 0: a command per scan only, held until the next.
        broadcast_motion: use the teammates' relayed odometry (:meth:`AgentCore.on_motion`); default
            the scenario's ``sensing.perception.broadcast_motion``.
        motion_timeout: s after which a teammate's relayed pose is too old to move its estimate;
            default 0.5.
        link_latency: s of delay the formation gain bound allows for on top of the control period
            when commands run between scans (odometry and broadcasts over the network); default
            0.02. See :attr:`AgentCore.loop_period`.
    """

    robot: int
    centroid: str | None = None
    scan_timeout: float = 0.6
    odom_timeout: float = 0.25
    neighbour_timeout: float = 1.0
    prior: str = "start"
    lidar: LidarConfig = field(default_factory=LidarConfig)
    odom_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sample_gain: float | None = None
    perception: str = "fast"
    control_rate: float = 50.0
    broadcast_motion: bool | None = None
    motion_timeout: float = 0.5
    link_latency: float = 0.02


@dataclass(frozen=True)
class Warning_:
    """An active warning: ``code`` is stable (scan_stale, odom_stale, neighbour_lost, stalled,
    unreachable, waiting), ``message`` says what to do."""

    code: str
    message: str


CONTROLLERS = ("reactive", "dwa")


def check_scenario(scenario: Scenario) -> None:
    """Raise ValueError if the agent cannot run this scenario's controller."""
    if scenario.controller.type not in CONTROLLERS:
        raise ValueError(
            f"controller.type: {scenario.controller.type} is not available in the ROS agent; "
            f"use one of {', '.join(CONTROLLERS)}"
        )


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


class AgentCore:
    """Robot ``settings.robot``'s perception, controller and watchdog.

    Args:
        scenario: the validated scenario (formation, graph, gains, goal, actuator, success).
        settings: agent settings.

    Raises:
        ValueError: robot index out of range, or an unsupported centroid source.
    """

    def __init__(self, scenario: Scenario, settings: AgentSettings):
        s = scenario
        check_scenario(s)
        n = s.n_robots
        i = settings.robot
        if not 0 <= i < n:
            raise ValueError(f"robot {i} does not exist: the scenario has robots 0..{n - 1}")
        centroid = settings.centroid or (
            s.controller.centroid if s.controller.centroid in CENTROIDS else "local"
        )
        if centroid not in CENTROIDS:
            raise ValueError(
                f"centroid source {centroid!r} needs a master; use one of {', '.join(CENTROIDS)}"
            )
        if settings.prior not in ("start", "formation"):
            raise ValueError(f"prior must be 'start' or 'formation', got {settings.prior!r}")
        for name in PERIODS:
            v = float(getattr(settings, name))
            if not math.isfinite(v) or v < 0 or (v == 0 and name not in NON_NEGATIVE):
                kind = "non-negative" if name in NON_NEGATIVE else "positive"
                raise ValueError(f"{name} must be a {kind} finite number, got {v}")
        if settings.perception not in PERCEPTIONS:
            raise ValueError(
                f"perception must be one of {', '.join(PERCEPTIONS)}, got {settings.perception!r}"
            )
        self.scenario = s
        self.settings = settings
        self.robot = i
        self.centroid = centroid
        self.dt = float(s.sim.dt)
        self.is_dwa = s.controller.type == "dwa"
        pc = s.sensing.perception
        self.broadcast = bool(
            pc.broadcast_motion if settings.broadcast_motion is None else settings.broadcast_motion
        )
        self.compensate = bool(pc.compensate_motion)
        self.control_period = 1.0 / settings.control_rate if settings.control_rate > 0 else 0.0
        nbr, w, cnt = neighbour_table(n, s.formation.edge_array(), s.formation.weight_array())
        self.diameter = graph_diameter(nbr, cnt)
        weight_of = {int(j): float(wt) for j, wt in zip(nbr[i, : cnt[i]], w[i, : cnt[i]], strict=True)}
        desired = s.formation.position_array()
        self.offset_to_centre = desired.mean(axis=0) - desired[i]
        self.others = [j for j in range(n) if j != i]
        prior_src = np.asarray(s.robots.start, dtype=np.float64) if settings.prior == "start" else desired
        self._prior_world = prior_src[self.others] - prior_src[i]
        self.tracker: NeighbourTracker | ScanPerception | None = None
        self.goal: list[tuple[float, float]] | None = None  # None: the scenario's goal
        self.set_lidar(settings.lidar)  # builds the ReactiveAgent
        self.neighbours = list(self.agent.neighbours)
        self.weights = np.array([weight_of[j] for j in self.neighbours])
        self._idx = [self.others.index(j) for j in self.neighbours]
        k = len(self.neighbours)
        self.zeta_nbr = np.zeros((k, 2))
        self.halt_nbr = np.zeros(k)
        self.centroid_nbr = np.full((k, 2), np.nan)
        self.v_dwa_nbr = np.zeros((k, 2))  # the neighbours' broadcast DWA velocities (DWA only)
        self.heard = np.full(k, -math.inf)  # last time each neighbour's ζ arrived (s)
        self.ever_heard = np.zeros(k, dtype=bool)
        self.pose: tuple[float, float, float] | None = None  # world x, y, yaw
        self.odom_vel = (0.0, 0.0, 0.0)  # world vx, vy and yaw rate
        self.odom_t = -math.inf
        self.scan_t = -math.inf
        self.last_scan_pose: tuple[float, float, float] | None = None
        self.u = np.zeros(2)
        self.best = math.inf
        self.best_t = 0.0
        self.start_t: float | None = None
        self.stepped = False
        self.unreachable = False
        self.blocked_scans = 0
        self.neighbour_states = np.full(len(self.others), int(NeighbourState.LOST))
        # the newest relayed pose of every robot: t, x, y, yaw, vx, vy (world frame; NaN: never heard)
        self.heard_motion = np.full((n, 6), np.nan)
        # the last scan, world-aligned, and where the robot and (by their broadcast) the others were
        self.scan_rel = np.zeros((len(self.others), 2))
        self.scan_valid = np.zeros(len(self.others), dtype=bool)
        self.scan_away = np.zeros((0, 2))
        self.scan_xy = np.zeros(2)
        self.scan_others = np.full((len(self.others), 2), np.nan)
        self._obs: AgentObservation | None = None  # the observation the controller holds
        self.t_ctrl: float | None = None  # time the controller state is integrated to
        self.t_event = -math.inf  # time of the last command

    def _build_agent(self) -> None:
        """The registered per-robot law for this robot (``core.registry.make_robot_law``), with the
        agent's centroid source, the current goal and the formation gain ``control.gains`` decides
        for this agent's loop (:attr:`loop_period`). Its state starts from zero."""
        s = self.scenario
        c = s.controller
        ctrl: dict[str, Any] = {"centroid": self.centroid}
        if self.settings.sample_gain is not None:
            ctrl["fixes"] = c.fixes.model_copy(update={"sampled_gain": float(self.settings.sample_gain)})
        update: dict[str, Any] = {"controller": c.model_copy(update=ctrl)}
        if self.goal is not None:
            update["goal"] = s.goal.model_copy(update={"position": self.goal[0], "waypoints": None})
        self.control_scenario = s.model_copy(update=update)
        self.agent: RobotLaw = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        g = self.control_scenario.goal
        self.path = np.asarray(g.points, dtype=np.float64).reshape(-1, 2)
        self.cum = cumulative_length(self.path)

    @property
    def zeta(self) -> np.ndarray:
        """(2,) ζ_i, the avoidance state this robot broadcasts."""
        return self.agent.zeta

    @property
    def loop_period(self) -> float:
        """The period the formation gain is bounded for (s, :func:`formation_gain`): the scan period
        when the neighbours' positions only change at scans; with commands between scans from the
        teammates' broadcast odometry, the control period plus ``link_latency``.

        A delay τ in the formation loop, ẋ = −c L x(t − τ), is stable while c λ_max(L) τ < π/2
        (λ_max ≤ 2 d_i by Gershgorin); the bound c ≤ κ / (2 (T + τ_allowed) d_i) keeps that true
        for real delays up to about (π/2) (T + τ_allowed) / κ — 63 ms at 50 Hz with 20 ms allowed,
        κ = 1. At the full gain the real-time bridge on a loaded 2-core machine (odometry up to
        70 ms late) made exp2's formation ring (RMSE 0.075 m against 0.012 m; docs/ros2.md)."""
        if self.control_period > 0 and self.broadcast:
            return self.control_period + float(self.settings.link_latency)
        return self.lidar.period

    @property
    def timing(self) -> LoopTiming:
        """The loop this agent closes, for ``control.gains`` (its :attr:`loop_period`)."""
        return LoopTiming(self.loop_period)

    def set_lidar(self, cfg: LidarConfig) -> None:
        """The lidar's geometry and rate (the node takes them from the first LaserScan, before any
        control step: the controller is rebuilt for the scan period)."""
        self.lidar = cfg
        self.tracker = None  # the compiled tracker holds the beam geometry: rebuilt at the next scan
        self._build_agent()

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) everything a scan runs, without touching the state,
        so the first real scan is answered in milliseconds instead of seconds."""
        if self.settings.perception == "fast":
            compile_scan_perception(self.lidar)
        else:
            ranges = np.full(self.lidar.beams, np.inf)
            ranges[: max(self.lidar.beams // 8, 1)] = 2.0
            perceive(ranges, self.lidar, NeighbourTracker(self.others, self._prior_world))
        k = len(self.agent.neighbours)
        throwaway = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        throwaway.step(
            AgentObservation(
                position=np.zeros(2),
                rel=np.zeros((k, 2)),
                away=np.ones((1, 2)),
                robots=np.ones((1, 2)),
                estimate_nbr=np.zeros((k, 2)),
                v_dwa_nbr=np.zeros((k, 2)),
            ),
            self.dt,
        )

    # --- inputs --------------------------------------------------------------------------------

    def set_goal(self, points: list[tuple[float, float]]) -> None:
        """A new centroid goal point (world frame): the controller restarts from zero state."""
        self.goal = [(float(points[-1][0]), float(points[-1][1]))]
        self._build_agent()
        self.best = math.inf
        self.best_t = self.scan_t if self.scan_t > -math.inf else 0.0

    def on_odom(
        self, x: float, y: float, yaw: float, t: float, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0
    ) -> None:
        """Own odometry at time t: pose in the odometry frame, twist (vx, vy, wz) in the body frame."""
        ox, oy, oyaw = self.settings.odom_origin
        c, s = math.cos(oyaw), math.sin(oyaw)
        self.pose = (ox + c * x - s * y, oy + s * x + c * y, yaw + oyaw)
        cy, sy = math.cos(self.pose[2]), math.sin(self.pose[2])
        self.odom_vel = (cy * vx - sy * vy, sy * vx + cy * vy, wz)
        self.odom_t = t

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """The odometry pose extrapolated to time t with the odometry's own twist.

        Scans and odometry arrive on separate topics, so the latest odometry can be older (or
        newer) than the scan; a local centroid estimate that lags by a different amount on every
        robot would bend the formation by the group term's disagreement.
        """
        assert self.pose is not None
        dt = min(max(t - self.odom_t, -self.settings.odom_timeout), self.settings.odom_timeout)
        x, y, yaw = self.pose
        vx, vy, wz = self.odom_vel
        return x + vx * dt, y + vy * dt, yaw + wz * dt

    def on_neighbour_zeta(self, j: int, zx: float, zy: float, t: float, halt: float = 0.0) -> None:
        """Neighbour j's broadcast ζ_j, heard at time t, with its halt level (0 = moving)."""
        k = self.neighbours.index(j)
        self.zeta_nbr[k] = (zx, zy)
        self.halt_nbr[k] = halt
        self.heard[k] = t
        self.ever_heard[k] = True

    def on_neighbour_dwa(self, j: int, vx: float, vy: float) -> None:
        """Neighbour j's broadcast DWA velocity v_j^dwa (world frame, m/s; DWA's agreement term)."""
        if math.isfinite(vx) and math.isfinite(vy):
            self.v_dwa_nbr[self.neighbours.index(j)] = (vx, vy)

    @property
    def v_dwa(self) -> np.ndarray | None:
        """(2,) the DWA velocity this robot broadcasts (DWA only, else None)."""
        return None if self.agent.v_dwa is None else self.agent.v_dwa.copy()

    def on_neighbour_centroid(self, j: int, cx: float, cy: float) -> None:
        """Neighbour j's centroid estimate x_j (consensus source)."""
        self.centroid_nbr[self.neighbours.index(j)] = (cx, cy)

    def fault(self, t: float) -> str | None:
        """Why this robot stops on its own at time t (stale scan or odometry, lost neighbour), or None."""
        if t - self.scan_t > self.settings.scan_timeout:
            return f"scan {t - self.scan_t:.2f} s old"
        if t - self.odom_t > self.settings.odom_timeout:
            return f"odometry {t - self.odom_t:.2f} s old"
        lost = self._lost_neighbours(t)
        if lost:
            return "neighbour " + ", ".join(map(str, lost)) + " not heard"
        if self.agent.unreachable:
            return "the planner found no path to the goal"
        return None

    def halt_level(self, t: float) -> int:
        """0 while moving; 1 when this robot stopped for its own reason (stale sensor, lost neighbour);
        h + 1 when the nearest halted neighbour reports level h.

        The level is the hop distance to the fault, so a stop spreads through the whole (connected)
        formation instead of leaving the far robots driving into the stopped ones, and clears again
        when the fault does: a level is at most the graph's diameter D + 1 (the robot farthest from the
        fault), so relayed levels that no longer lead to a fault count up past it within D + 1 scans
        and lapse.
        """
        if self.pose is None or self.scan_t == -math.inf:
            return 0
        if self.fault(t):
            return 1
        levels = [h for h in self.halt_nbr if h > 0]
        m = int(min(levels)) if levels else 0
        return m + 1 if 0 < m <= self.diameter else 0

    # --- per scan --------------------------------------------------------------------------------

    def on_motion(self, rows: np.ndarray) -> None:
        """A graph neighbour's motion broadcast: rows (robot, t, x, y, yaw, vx, vy), its own odometry
        pose and world velocity and the newest it heard of every other robot (see :meth:`motion_rows`).

        Keeps the newest row per robot; rows about this robot, unknown robots or with non-finite
        values are ignored. Raises ValueError for an array that is not (R, 7).
        """
        a = np.asarray(rows, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != len(MOTION_FIELDS):
            raise ValueError(f"motion rows must be (R, {len(MOTION_FIELDS)}), got shape {a.shape}")
        n = self.heard_motion.shape[0]
        for row in a:
            if not np.all(np.isfinite(row)):
                continue
            j = int(row[0])
            if j != row[0] or not 0 <= j < n or j == self.robot:
                continue
            if not self.heard_motion[j, 0] >= row[1]:  # NaN (never heard) or older
                self.heard_motion[j] = row[1:]

    def motion_rows(self, t: float) -> np.ndarray:
        """(R, 7) rows (robot, t, x, y, yaw, vx, vy) this robot broadcasts at time t: its own
        odometry pose extrapolated to t and world velocity, then the newest row it heard of every
        other robot (relayed, so a robot's odometry reaches every robot of a connected graph, hop by
        hop, through graph neighbours only). Empty before the first odometry."""
        if self.pose is None:
            return np.zeros((0, len(MOTION_FIELDS)))
        x, y, yaw = self.pose_at(t)
        own = [float(self.robot), t, x, y, yaw, self.odom_vel[0], self.odom_vel[1]]
        known = np.flatnonzero(np.isfinite(self.heard_motion[:, 0]))
        rows = np.empty((1 + known.size, len(MOTION_FIELDS)))
        rows[0] = own
        rows[1:, 0] = known
        rows[1:, 1:] = self.heard_motion[known]
        return rows

    def _others_at(self, t: float) -> np.ndarray:
        """(T, 2) world positions of every other robot at time t from their relayed odometry
        (extrapolated with their velocity, at most ``odom_timeout``); NaN rows where nothing recent
        enough was heard or ``broadcast_motion`` is off."""
        h = self.heard_motion[self.others]
        if not self.broadcast:
            return np.full((len(self.others), 2), np.nan)
        age = t - h[:, 0]
        lim = self.settings.odom_timeout
        dt = np.clip(age, -lim, lim)
        out = h[:, 1:3] + h[:, 4:6] * dt[:, None]
        out[~(age <= self.settings.motion_timeout)] = np.nan  # also NaN ages: never heard
        return out

    def on_scan(self, ranges: np.ndarray, t: float) -> np.ndarray:
        """Perceive one scan taken at time t and return the body-frame command (vx, vy) in m/s.

        Call :meth:`advance` after the command is sent. Returns zeros while unsafe (no odometry yet,
        a stale sensor, a lost or halted neighbour): a stopped robot's controller does not run.
        """
        self.scan_t = t
        if self.pose is None or t - self.odom_t > self.settings.odom_timeout:
            return self._stop()
        x, y, yaw = self.pose_at(t)
        if self.start_t is None:
            self.start_t = t
            self.best_t = t
            # a neighbour that never speaks is lost one timeout after this robot started
            self.heard[~self.ever_heard] = t
        motion = None
        others = self._others_at(t)
        nbr_motion = None
        if self.last_scan_pose is not None:
            px, py, pyaw = self.last_scan_pose
            d = _rot(-pyaw) @ np.array([x - px, y - py])
            motion = (float(d[0]), float(d[1]), float(yaw - pyaw))
            if self.broadcast:
                # the teammates' displacements since the previous scan, in its robot frame (a NaN
                # row: not heard at one of the two scans); rows @ R(pyaw) = R(−pyaw) · each row
                nbr_motion = (others - self.scan_others) @ _rot(pyaw)
        self.last_scan_pose = (x, y, yaw)
        states, rel, valid, away, blocked = self._perceive(ranges, motion, x, y, yaw, nbr_motion)
        self.neighbour_states = states
        r = _rot(yaw)
        self.scan_rel = rel @ r.T  # robot frame → world axes
        self.scan_valid = np.asarray(valid, dtype=bool)
        self.scan_away = away @ r.T
        self.scan_xy = np.array([x, y])
        self.scan_others = others
        self.blocked_scans = self.blocked_scans + 1 if blocked else 0
        # a single scan can mistake a shroud for an obstacle; a slot blocked on 3 scans in a row is not
        self.unreachable = self.blocked_scans >= 3
        if self.halt_level(t) > 0:
            return self._stop()
        u = self._control(t, x, y, yaw, force=True)
        assert u is not None
        return u

    def on_tick(self, t: float) -> np.ndarray | None:
        """Between scans: the body-frame command (vx, vy) at time t from the last scan moved by the
        odometry since it (own and, with ``broadcast_motion``, the teammates'), or None when there is
        nothing new to send (ticks are off, no scan yet, the robot is stopped — the watchdog sends
        the zeros — or the controller is already integrated past t)."""
        # a held observation exists only after a scan's command (and is dropped when the robot stops)
        if self.control_period <= 0 or self._obs is None or self.pose is None:
            return None
        if self.halt_level(t) > 0 or t - self.odom_t > self.settings.odom_timeout:
            return None
        x, y, yaw = self.pose_at(t)
        return self._control(t, x, y, yaw, force=False)

    def _observation(self, t: float, x: float, y: float) -> AgentObservation:
        """The observation at time t: the last scan moved by the odometry since it (the
        :func:`omniform.simulation.sensors.between_scans.observe_between_scans` rules)."""
        rel = self.scan_rel
        away = self.scan_away
        if self.compensate:
            m = np.array([x, y]) - self.scan_xy
            rel = rel - m
            away = away + m
            if self.broadcast:
                d = self._others_at(t) - self.scan_others
                rel = rel + np.where(np.isnan(d), 0.0, d)
        # a stale or absent neighbour estimate is sent to the controller as not seen
        est_nbr = np.where(np.isfinite(self.centroid_nbr), self.centroid_nbr, self.agent.estimate)
        return AgentObservation(
            position=np.array([x, y]),
            rel=rel[self._idx].reshape(-1, 2),
            rel_valid=self.scan_valid[self._idx],
            away=away,
            robots=-rel[self.scan_valid],
            zeta_nbr=self.zeta_nbr.copy(),
            estimate_nbr=est_nbr,
            v_dwa_nbr=self.v_dwa_nbr.copy() if self.is_dwa else None,
        )

    def _control(self, t: float, x: float, y: float, yaw: float, force: bool) -> np.ndarray | None:
        """Integrate the controller from where it is to t with the observation it held since the
        last command (zero-order hold, ``sim.dt`` sub-steps), then take the step from t with the new
        observation and return its command in the body frame. Without ``force`` nothing happens
        (None) while the state is already integrated to t or beyond."""
        h = self.dt
        if self.t_ctrl is None or self._obs is None:
            n = 1  # (re)start: a stopped robot's controller did not run meanwhile
            t0 = t
        else:
            n = round((t - self.t_ctrl) / h) + 1
            # catching up more than a scan timeout means the node stalled: the watchdog stopped it
            n = min(n, round(self.settings.scan_timeout / h) + 1)
            t0 = self.t_ctrl
            if n < 1:
                if not force:
                    return None
                n = 1
        held = self._obs
        if held is not None:
            for _ in range(n - 1):
                self.agent.step(held, h)
        obs = self._observation(t, x, y)
        ux, uy = self.agent.step(obs, h)
        self._obs = obs
        self.t_ctrl = t0 + n * h
        self.t_event = t
        self.stepped = True
        self._track_progress(t)
        c, s = math.cos(yaw), math.sin(yaw)
        self.u[:] = (c * ux + s * uy, -s * ux + c * uy)  # world → body frame
        return self.u.copy()

    def _stop(self) -> np.ndarray:
        self._obs = None
        self.t_ctrl = None
        self.u[:] = 0.0
        return self.u.copy()

    def advance(self) -> None:
        """With ``control_rate`` 0 (a command per scan only), integrate the controller state over the
        rest of the scan period now, with this scan's inputs held, after the command is out, so the
        next scan's command does not wait for it. With ticks the catch-up is a step or two per tick
        and happens in :meth:`on_tick`."""
        if self._obs is None or self.t_ctrl is None or self.control_period > 0:
            return
        m = round((self.t_event + self.lidar.period - self.t_ctrl) / self.dt)
        for _ in range(max(m, 0)):
            self.agent.step(self._obs, self.dt)
        self.t_ctrl += max(m, 0) * self.dt

    def centroid_estimate(self) -> tuple[float, float] | None:
        """The centroid estimate x_i this robot broadcasts (consensus) or uses (local)."""
        if not self.stepped:
            return None
        return float(self.agent.estimate[0]), float(self.agent.estimate[1])

    def _track_progress(self, t: float) -> None:
        ref = self.agent.reference
        progress = (float(self.cum[-1]) - self.agent.ref_s) + float(np.hypot(*(self.agent.estimate - ref)))
        if progress < self.best - float(self.scenario.success.stall_progress):
            self.best = progress
            self.best_t = t

    def _perceive(
        self,
        ranges: np.ndarray,
        motion: tuple[float, float, float] | None,
        x: float,
        y: float,
        yaw: float,
        nbr_motion: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """One scan through the configured perception: (states (K,), rel (K, 2), valid (K,), away
        (M, 2), goal slot blocked), robot frame, K = every other robot."""
        # the robot's own goal slot (final goal + p*_i − p*_cen) in the robot frame, if in lidar range
        gx, gy = self.path[-1] - self.offset_to_centre
        slot = _rot(-yaw) @ np.array([gx - x, gy - y])
        in_range = math.hypot(*slot) <= 0.9 * self.lidar.max_range
        margin = float(self.scenario.robots.radius) + 0.05  # the body radius + 5 cm
        fast = self.settings.perception == "fast"
        if self.tracker is None:
            prior = self._prior_world @ _rot(yaw)  # row form of R(−yaw)·v: world → robot frame
            self.tracker = (
                ScanPerception(self.others, prior, self.lidar)
                if fast
                else NeighbourTracker(self.others, prior)
            )
        if isinstance(self.tracker, ScanPerception):
            f = self.tracker.update(ranges, motion, slot if in_range else None, margin, nbr_motion)
            return f.states, f.rel, f.valid, f.away, bool(f.blocked)
        res = perceive(ranges, self.lidar, self.tracker, motion, neighbour_motion=nbr_motion)
        nb = res.neighbours
        assert nb is not None
        blocked = in_range and self._slot_in_shapes(res, slot, margin)
        return nb.states.copy(), nb.rel, nb.valid, res.obstacles.away, blocked

    @staticmethod
    def _slot_in_shapes(res: Perception, rob: np.ndarray, margin: float) -> bool:
        """Whether ``rob`` (robot frame) is inside a seen obstacle: inside a fitted circle, or within
        ``margin`` of the returns of any other outline."""
        for shape, c_idx in zip(res.obstacles.shapes, res.obstacles.cluster, strict=True):
            if shape.kind == "circle":
                if math.hypot(*(rob - shape.center)) < shape.radius + margin:
                    return True
                continue
            pts = np.asarray(res.clusters[int(c_idx)].points).reshape(-1, 2)
            if pts.size and float(np.min(np.hypot(*(pts - rob).T))) < margin:
                return True
        return False

    def _lost_neighbours(self, t: float) -> list[int]:
        k = len(self.neighbours)
        return [self.neighbours[m] for m in range(k) if t - self.heard[m] > self.settings.neighbour_timeout]

    # --- watchdog and status ---------------------------------------------------------------------

    def check(self, t: float) -> tuple[bool, list[Warning_]]:
        """Watchdog at time t: (safe to move, active warnings). The node publishes a zero command
        whenever it is not safe."""
        ws: list[Warning_] = []
        safe = True
        if self.pose is None or self.scan_t == -math.inf:
            ws.append(Warning_("waiting", "waiting for the first scan and odometry"))
            return False, ws
        if t - self.scan_t > self.settings.scan_timeout:
            safe = False
            ws.append(
                Warning_(
                    "scan_stale",
                    f"no scan for {t - self.scan_t:.2f} s: stopped; check the lidar driver and its USB/power",
                )
            )
        if t - self.odom_t > self.settings.odom_timeout:
            safe = False
            ws.append(
                Warning_(
                    "odom_stale", f"no odometry for {t - self.odom_t:.2f} s: stopped; check the base driver"
                )
            )
        lost = self._lost_neighbours(t)
        if lost:
            safe = False
            ws.append(
                Warning_(
                    "neighbour_lost",
                    "neighbour lost: robot "
                    + ", ".join(map(str, lost))
                    + f" not heard for > {self.settings.neighbour_timeout:.1f} s; stopped",
                )
            )
        halted = [self.neighbours[k] for k, h in enumerate(self.halt_nbr) if h > 0]
        if not ws and self.halt_level(t) > 1:
            safe = False
            ws.append(
                Warning_(
                    "neighbour_halted",
                    "stopped because robot " + ", ".join(map(str, halted)) + " stopped for safety",
                )
            )
        at_goal = (
            self.agent.goal_reached_reference
            and float(np.hypot(*(self.agent.estimate - self.path[-1]))) <= self.scenario.goal.tolerance
        )
        if (
            self.start_t is not None
            and not at_goal
            and t - self.best_t > float(self.scenario.success.stall_time)
        ):
            ws.append(Warning_("stalled", f"no progress toward the goal for {t - self.best_t:.0f} s"))
        if self.unreachable:
            ws.append(
                Warning_("unreachable", "the goal slot of this robot is inside an obstacle seen by the lidar")
            )
        if self.agent.unreachable:
            safe = False
            ws.append(
                Warning_(
                    "unreachable",
                    "stopped: the planner finds no path to the goal on the map this robot has seen; "
                    "give another goal",
                )
            )
        return safe, ws

    def status(self, t: float) -> dict[str, Any]:
        """The status object published as JSON on ``<ns>/status``."""
        safe, ws = self.check(t)
        est = self.centroid_estimate()
        return {
            "robot": self.robot,
            "t": round(t, 3),
            "state": "moving" if safe else "stopped",
            "warnings": [{"code": w.code, "message": w.message} for w in ws],
            "controller": self.scenario.controller.type,
            "zeta": [round(float(v), 4) for v in self.zeta],
            "v_dwa": None if self.v_dwa is None else [round(float(v), 4) for v in self.v_dwa],
            "centroid_estimate": None if est is None else [round(float(v), 4) for v in est],
            "neighbours_tracked": {
                str(j): NeighbourState(int(s)).name.lower()
                for j, s in zip(self.others, self.neighbour_states, strict=True)
            },
        }
