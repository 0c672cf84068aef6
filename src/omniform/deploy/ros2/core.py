"""One robot's agent, free of ROS: scan + odometry + neighbours' broadcasts → velocity command and status.

The ROS 2 node (:mod:`omniform.deploy.ros2.agent_node`) feeds an :class:`AgentCore` with what arrives on
its topics and publishes what it returns; tests drive it directly. Per scan it runs the simulators'
compiled perception (:class:`omniform.perception.fast_scan.ScanPerception`, the single-scan entry of
the batched kernel; ``perception="reference"`` runs the pure-numpy library
:func:`omniform.perception.pipeline.perceive` with a
:class:`~omniform.perception.neighbours.NeighbourTracker` instead, with the same results), tracking
every other robot's identity, and the shared reactive law
(:class:`omniform.control.agent.ReactiveAgent`, eq. 3.2–3.11, the same compiled code as the batch
engines), from local information only: the robot's own
odometry, its scan, and its graph neighbours' broadcast ζ_j (and, with the ``consensus`` centroid,
their centroid estimates). There is no master: the centroid source is ``local`` (own position plus
the desired offset to the formation's centre) or ``consensus``.

Timing: the command is computed once per scan and held (zero-order hold), like a lidar-driven robot.
The controller's internal states (ζ, γ, ρ, the reference progress, the consensus correction) are
then integrated over the scan period in sub-steps of the scenario's ``sim.dt`` with this scan's
inputs held (:meth:`AgentCore.advance`, after the command is out), so the diffusion
ζ' = c_ζ Σ w_ij (ζ_j − ζ_i) + u_α stays stable at a 5.5 Hz scan rate where a single Euler step of
0.18 s would not (c_ζ·T·λ_max(L) ≫ 2). The formation gain is bounded for the same reason
(:func:`formation_gain`).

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
from omniform.control.agent import AgentObservation, ReactiveAgent
from omniform.control.reference import cumulative_length
from omniform.deploy.ros2.sampled import formation_gain, graph_diameter
from omniform.formation.graph import neighbour_table
from omniform.perception.fast_scan import ScanPerception, compile_scan_perception
from omniform.perception.lidar import LidarConfig
from omniform.perception.neighbours import NeighbourState, NeighbourTracker
from omniform.perception.pipeline import Perception, perceive

__all__ = ["AgentCore", "AgentSettings", "Warning_", "check_scenario", "formation_gain", "graph_diameter"]

CENTROIDS = ("local", "consensus")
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
            the scan period and d_i = Σ_j w_ij (0 = no limit); default 1. See :func:`formation_gain`.
        perception: ``fast`` (compiled, default: ≈ 0.1 ms per scan) or ``reference`` (the pure-numpy
            library, milliseconds per scan); both give the same neighbours and obstacles.
    """

    robot: int
    centroid: str | None = None
    scan_timeout: float = 0.6
    odom_timeout: float = 0.25
    neighbour_timeout: float = 1.0
    prior: str = "start"
    lidar: LidarConfig = field(default_factory=LidarConfig)
    odom_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sample_gain: float = 1.0
    perception: str = "fast"


@dataclass(frozen=True)
class Warning_:
    """An active warning: ``code`` is stable (scan_stale, odom_stale, neighbour_lost, stalled,
    unreachable, waiting), ``message`` says what to do."""

    code: str
    message: str


def check_scenario(scenario: Scenario) -> None:
    """Raise ValueError if the agent cannot run this scenario's controller."""
    if scenario.controller.type != "reactive":
        raise ValueError(
            f"controller.type: {scenario.controller.type} is not available in the ROS agent yet (the DWA "
            "controller runs batched over all robots and has no per-robot step); use "
            "--set controller.type=reactive"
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
        if settings.perception not in PERCEPTIONS:
            raise ValueError(
                f"perception must be one of {', '.join(PERCEPTIONS)}, got {settings.perception!r}"
            )
        self.scenario = s
        self.settings = settings
        self.robot = i
        self.centroid = centroid
        self.dt = float(s.sim.dt)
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
        self._obs: AgentObservation | None = None

    def _build_agent(self) -> None:
        """The shared controller for this robot, with the agent's centroid source, the formation gain
        bounded for the scan period, and the current goal. Its state starts from zero."""
        s = self.scenario
        c = s.controller
        degree = float(s.formation.laplacian()[self.robot, self.robot])
        gains = c.gains.model_copy(
            update={
                "c_f": formation_gain(
                    float(c.gains.c_f), self.lidar.period, degree, self.settings.sample_gain
                )
            }
        )
        update: dict[str, Any] = {
            "controller": c.model_copy(update={"centroid": self.centroid, "gains": gains})
        }
        if self.goal is not None:
            update["goal"] = s.goal.model_copy(update={"position": self.goal[0], "waypoints": None})
        self.control_scenario = s.model_copy(update=update)
        self.agent = ReactiveAgent(self.control_scenario, self.robot)
        g = self.control_scenario.goal
        self.path = np.asarray(g.points, dtype=np.float64).reshape(-1, 2)
        self.cum = cumulative_length(self.path)

    @property
    def zeta(self) -> np.ndarray:
        """(2,) ζ_i, the avoidance state this robot broadcasts."""
        return self.agent.zeta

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
        ReactiveAgent(self.control_scenario, self.robot).step(
            AgentObservation(
                position=np.zeros(2),
                rel=np.zeros((k, 2)),
                away=np.ones((1, 2)),
                robots=np.ones((1, 2)),
                estimate_nbr=np.zeros((k, 2)),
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

    def on_scan(self, ranges: np.ndarray, t: float) -> np.ndarray:
        """Perceive one scan taken at time t and return the body-frame command (vx, vy) in m/s.

        Call :meth:`advance` after the command is sent. Returns zeros while unsafe (no odometry yet,
        a stale sensor, a lost or halted neighbour): a stopped robot's controller does not run.
        """
        self.scan_t = t
        self._obs = None
        if self.pose is None or t - self.odom_t > self.settings.odom_timeout:
            self.u[:] = 0.0
            return self.u.copy()
        x, y, yaw = self.pose_at(t)
        if self.start_t is None:
            self.start_t = t
            self.best_t = t
            # a neighbour that never speaks is lost one timeout after this robot started
            self.heard[~self.ever_heard] = t
        motion = None
        if self.last_scan_pose is not None:
            px, py, pyaw = self.last_scan_pose
            d = _rot(-pyaw) @ np.array([x - px, y - py])
            motion = (float(d[0]), float(d[1]), float(yaw - pyaw))
        self.last_scan_pose = (x, y, yaw)
        states, rel, valid, away, blocked = self._perceive(ranges, motion, x, y, yaw)
        self.neighbour_states = states
        r = _rot(yaw)
        rel_all = rel @ r.T  # robot frame → world axes
        # a stale or absent neighbour estimate is sent to the controller as not seen
        est_nbr = np.where(np.isfinite(self.centroid_nbr), self.centroid_nbr, self.agent.estimate)
        self._obs = AgentObservation(
            position=np.array([x, y]),
            rel=rel_all[self._idx].reshape(-1, 2),
            rel_valid=valid[self._idx],
            away=away @ r.T,
            robots=-rel_all[valid],
            zeta_nbr=self.zeta_nbr.copy(),
            estimate_nbr=est_nbr,
        )
        self.blocked_scans = self.blocked_scans + 1 if blocked else 0
        # a single scan can mistake a shroud for an obstacle; a slot blocked on 3 scans in a row is not
        self.unreachable = self.blocked_scans >= 3
        if self.halt_level(t) > 0:
            self._obs = None
            self.u[:] = 0.0
            return self.u.copy()
        ux, uy = self.agent.step(self._obs, self.dt)
        self.stepped = True
        self._track_progress(t)
        c, s = math.cos(yaw), math.sin(yaw)
        self.u[:] = (c * ux + s * uy, -s * ux + c * uy)  # world → body frame
        return self.u.copy()

    def advance(self) -> None:
        """Integrate the controller state over the rest of the scan period with this scan's inputs
        held (the first ``sim.dt`` was taken by :meth:`on_scan`)."""
        if self._obs is None:
            return
        for _ in range(max(round(self.lidar.period / self.dt) - 1, 0)):
            self.agent.step(self._obs, self.dt)
        self._obs = None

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
        self, ranges: np.ndarray, motion: tuple[float, float, float] | None, x: float, y: float, yaw: float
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
            f = self.tracker.update(ranges, motion, slot if in_range else None, margin)
            return f.states, f.rel, f.valid, f.away, bool(f.blocked)
        res = perceive(ranges, self.lidar, self.tracker, motion)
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
            "zeta": [round(float(v), 4) for v in self.zeta],
            "centroid_estimate": None if est is None else [round(float(v), 4) for v in est],
            "neighbours_tracked": {
                str(j): NeighbourState(int(s)).name.lower()
                for j, s in zip(self.others, self.neighbour_states, strict=True)
            },
        }
