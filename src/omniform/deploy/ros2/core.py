"""One robot's agent, free of ROS: scan + odometry + neighbours' broadcasts → velocity command and status.

The ROS 2 node (:mod:`omniform.deploy.ros2.agent_node`) feeds an :class:`AgentCore` with what arrives
on its topics and publishes what it returns; tests drive it directly. It is put together from:

* :mod:`~omniform.deploy.ros2.motion`: the robot's own odometry and the *motion broadcast* that
  relays every robot's odometry over the graph;
* :mod:`~omniform.deploy.ros2.scan_view`: each scan through the simulators' compiled perception
  (:class:`omniform.perception.ScanPerception`), tracking every other robot's identity, and the
  last scan moved by odometry between scans;
* :mod:`~omniform.deploy.ros2.control_loop`: the registered per-robot law
  (``core.registry.make_robot_law``: the reactive law of eq. 3.2–3.11 or the DWA, the same compiled
  code as the batch engines), integrated in ``sim.dt`` sub-steps between commands;
* :mod:`~omniform.deploy.ros2.neighbour_links` and :mod:`~omniform.deploy.ros2.watchdog`: the graph
  neighbours' broadcasts, the stop rules and the status.

Everything is local information: the robot's own odometry, its scan, and its graph neighbours'
broadcasts (ζ_j, the relayed odometry and, with the ``consensus`` centroid, their centroid
estimates). There is no master: the centroid source is ``local`` (own position plus the desired
offset to the formation's centre) or ``consensus``.

Timing: a command is computed at every scan (:meth:`AgentCore.on_scan`) and, between scans, at
``control_rate`` (:meth:`AgentCore.on_tick`, 50 Hz by default) from the last scan moved by the
odometry since it, as ``sensing.mode: lidar`` does in the simulators. The formation gain is bounded
for the period at which the neighbours' positions reach it (:attr:`AgentCore.loop_period`, decided by
``control.gains``): the control period with the motion broadcast, the scan period without it
(``broadcast_motion`` off, or ``control_rate`` 0: a command per scan, held).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.control.gains import LoopTiming
from omniform.control.reference import cumulative_length
from omniform.core.parts import RobotLaw
from omniform.core.registry import make_robot_law
from omniform.core.types import RobotObservation
from omniform.deploy.ros2 import watchdog
from omniform.deploy.ros2.agent_settings import AgentSettings, Warning_, centroid_source
from omniform.deploy.ros2.control_loop import ControlLoop
from omniform.deploy.ros2.motion import MotionRelay, OwnOdometry
from omniform.deploy.ros2.neighbour_links import NeighbourLinks
from omniform.deploy.ros2.sampled import graph_diameter
from omniform.deploy.ros2.scan_view import ScanView
from omniform.formation.graph import neighbour_table
from omniform.perception import LidarConfig, compile_scan_perception
from omniform.simulation.sensors.lidar_sensing import lidar_config

__all__ = ["AgentCore"]


class AgentCore:
    """Robot ``settings.robot``'s perception, controller and watchdog.

    Args:
        scenario: the validated scenario (formation, graph, gains, goal, actuator, success, lidar).
        settings: agent settings.

    Raises:
        ValueError: robot index out of range, an unsupported centroid source or controller, or a bad
            setting (``agent_settings.centroid_source``).

    Attributes:
        odom, relay, scan, loop, links: the pieces (see the module docstring).
        neighbours: the graph neighbours j (the row order of ``links``); others: every other robot.
        scan_t: time of the last scan (s); start_t: time of the first command (None before).
    """

    def __init__(self, scenario: Scenario, settings: AgentSettings):
        s = scenario
        self.centroid = centroid_source(s, settings)
        self.scenario = s
        self.settings = settings
        self.robot = i = settings.robot
        n = s.n_robots
        self.dt = float(s.sim.dt)
        self.is_dwa = s.controller.type == "dwa"
        pc = s.sensing.perception
        self.broadcast = bool(
            pc.broadcast_motion if settings.broadcast_motion is None else settings.broadcast_motion
        )
        self.control_period = 1.0 / settings.control_rate if settings.control_rate > 0 else 0.0
        nbr, _, cnt = neighbour_table(n, s.formation.edge_array(), s.formation.weight_array())
        self.diameter = graph_diameter(nbr, cnt)
        desired = s.formation.position_array()
        self.offset_to_centre = desired.mean(axis=0) - desired[i]
        self.others = [j for j in range(n) if j != i]
        prior = np.asarray(s.robots.start, dtype=np.float64) if settings.prior == "start" else desired
        lidar = lidar_config(s.sensing) if settings.lidar is None else settings.lidar
        self.odom = OwnOdometry(settings.odom_origin, settings.odom_timeout)
        self.relay = MotionRelay(
            i, n, self.others, self.broadcast, settings.motion_timeout, settings.odom_timeout
        )
        self.scan = ScanView(
            self.others, prior[self.others] - prior[i], lidar, self.broadcast, bool(pc.compensate_motion)
        )
        self.loop = ControlLoop(
            self.dt, settings.scan_timeout, self.control_period, float(s.success.stall_progress)
        )
        self.goal: list[tuple[float, float]] | None = None  # None: the scenario's goal
        self.set_lidar(lidar)  # builds the law
        self.neighbours = list(self.agent.neighbours)
        self.links = NeighbourLinks(self.neighbours)
        self._idx = [self.others.index(j) for j in self.neighbours]
        self.scan_t = -np.inf
        self.start_t: float | None = None

    # --- the law -------------------------------------------------------------------------------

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
        self.path = np.asarray(self.control_scenario.goal.points, dtype=np.float64).reshape(-1, 2)
        law = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        self.loop.set_law(law, float(cumulative_length(self.path)[-1]))

    @property
    def agent(self) -> RobotLaw:
        """The robot's law (``core.parts.RobotLaw``)."""
        return self.loop.law

    @property
    def lidar(self) -> LidarConfig:
        return self.scan.lidar

    @property
    def zeta(self) -> np.ndarray:
        """(2,) ζ_i, the avoidance state this robot broadcasts."""
        return self.agent.zeta

    @property
    def v_dwa(self) -> np.ndarray | None:
        """(2,) the DWA velocity this robot broadcasts (DWA only, else None)."""
        return None if self.agent.v_dwa is None else self.agent.v_dwa.copy()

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
        control step: the law is rebuilt for the scan period)."""
        self.scan.set_lidar(cfg)
        self._build_agent()

    def set_goal(self, points: list[tuple[float, float]]) -> None:
        """A new centroid goal point (world frame): the law restarts from zero state."""
        self.goal = [(float(points[-1][0]), float(points[-1][1]))]
        self._build_agent()
        self.loop.restart_progress(self.scan_t if self.scan_t > -np.inf else 0.0)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) everything a scan runs, without touching the state,
        so the first real scan is answered in milliseconds instead of seconds."""
        compile_scan_perception(self.lidar)
        k = len(self.agent.neighbours)
        throwaway = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        obs = RobotObservation(
            position=np.zeros(2),
            rel=np.zeros((k, 2)),
            away=np.ones((1, 2)),
            robots=np.ones((1, 2)),
            estimate_nbr=np.zeros((k, 2)),
            v_dwa_nbr=np.zeros((k, 2)),
        )
        throwaway.step(obs, self.dt)

    # --- inputs --------------------------------------------------------------------------------

    @property
    def odom_t(self) -> float:
        """Time of the latest odometry (s)."""
        return self.odom.t

    def on_odom(
        self, x: float, y: float, yaw: float, t: float, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0
    ) -> None:
        """Own odometry at time t: pose in the odometry frame, twist (vx, vy, wz) in the body frame."""
        self.odom.update(x, y, yaw, t, vx, vy, wz)

    def on_neighbour_zeta(self, j: int, zx: float, zy: float, t: float, halt: float = 0.0) -> None:
        """Neighbour j's broadcast ζ_j, heard at time t, with its halt level (0 = moving)."""
        self.links.on_zeta(j, zx, zy, t, halt)

    def on_neighbour_dwa(self, j: int, vx: float, vy: float) -> None:
        """Neighbour j's broadcast DWA velocity v_j^dwa (world frame, m/s; DWA's agreement term)."""
        self.links.on_dwa(j, vx, vy)

    def on_neighbour_centroid(self, j: int, cx: float, cy: float) -> None:
        """Neighbour j's centroid estimate x_j (consensus source)."""
        self.links.on_centroid(j, cx, cy)

    def on_motion(self, rows: np.ndarray) -> None:
        """A graph neighbour's motion broadcast (``motion.MotionRelay.on_motion``)."""
        self.relay.on_motion(rows)

    def motion_rows(self, t: float) -> np.ndarray:
        """(R, 7) the motion broadcast of this robot at time t (``motion.MotionRelay.rows``)."""
        return self.relay.rows(t, self.odom)

    # --- commands --------------------------------------------------------------------------------

    def on_scan(self, ranges: np.ndarray, t: float) -> np.ndarray:
        """Perceive one scan taken at time t and return the body-frame command (vx, vy) in m/s.

        Call :meth:`advance` after the command is sent. Returns zeros while unsafe (no odometry yet,
        a stale sensor, a lost or halted neighbour): a stopped robot's controller does not run.
        """
        self.scan_t = t
        if self.odom.pose is None or t - self.odom.t > self.settings.odom_timeout:
            return self.loop.stop()
        x, y, yaw = self.odom.at(t)
        if self.start_t is None:
            self.start_t = t
            self.loop.best_t = t
            self.links.start(t)
        slot = self.path[-1] - self.offset_to_centre  # the robot's own goal slot (final goal + p*_i − p*_cen)
        margin = float(self.scenario.robots.radius) + 0.05  # the body radius + 5 cm
        self.scan.take(ranges, (x, y, yaw), self.relay.others_at(t), slot, margin)
        if self.halt_level(t) > 0:
            return self.loop.stop()
        u = self.loop.command(t, yaw, lambda: self._observation(t, x, y), force=True)
        assert u is not None
        return u

    def on_tick(self, t: float) -> np.ndarray | None:
        """Between scans: the body-frame command (vx, vy) at time t from the last scan moved by the
        odometry since it (own and, with ``broadcast_motion``, the teammates'), or None when there is
        nothing new to send (ticks are off, no scan yet, the robot is stopped — the watchdog sends
        the zeros — or the controller is already integrated past t)."""
        # a held observation exists only after a scan's command (and is dropped when the robot stops)
        if self.control_period <= 0 or self.loop.held is None or self.odom.pose is None:
            return None
        if self.halt_level(t) > 0 or t - self.odom.t > self.settings.odom_timeout:
            return None
        x, y, yaw = self.odom.at(t)
        return self.loop.command(t, yaw, lambda: self._observation(t, x, y), force=False)

    def advance(self) -> None:
        """With ``control_rate`` 0, the law over the rest of the scan period now, after the command
        is out (``control_loop.ControlLoop.advance``)."""
        self.loop.advance(self.lidar.period)

    def _observation(self, t: float, x: float, y: float) -> RobotObservation:
        """The observation at time t: the last scan moved by the odometry since it."""
        rel, away = self.scan.moved(x, y, self.relay.others_at(t))
        # a stale or absent neighbour estimate is sent to the law as not seen
        links = self.links
        est_nbr = np.where(np.isfinite(links.centroid), links.centroid, self.agent.estimate)
        return RobotObservation(
            position=np.array([x, y]),
            rel=rel[self._idx].reshape(-1, 2),
            rel_valid=self.scan.valid[self._idx],
            away=away,
            robots=-rel[self.scan.valid],
            zeta_nbr=links.zeta.copy(),
            estimate_nbr=est_nbr,
            v_dwa_nbr=links.v_dwa.copy() if self.is_dwa else None,
        )

    def centroid_estimate(self) -> tuple[float, float] | None:
        """The centroid estimate x_i this robot broadcasts (consensus) or uses (local)."""
        if not self.loop.stepped:
            return None
        return float(self.agent.estimate[0]), float(self.agent.estimate[1])

    # --- watchdog and status (``watchdog``) ------------------------------------------------------

    def fault(self, t: float) -> str | None:
        """Why this robot stops on its own at time t, or None (``watchdog.fault``)."""
        return watchdog.fault(self, t)

    def halt_level(self, t: float) -> int:
        """The halt level this robot broadcasts at time t (``watchdog.halt_level``)."""
        return watchdog.halt_level(self, t)

    def check(self, t: float) -> tuple[bool, list[Warning_]]:
        """(safe to move, active warnings) at time t (``watchdog.check``)."""
        return watchdog.check(self, t)

    def status(self, t: float) -> dict[str, Any]:
        """The status object published as JSON on ``<ns>/status`` (``watchdog.status``)."""
        return watchdog.status(self, t)
