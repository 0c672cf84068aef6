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
* :mod:`~omniform.deploy.ros2.teammate_inputs`, :mod:`~omniform.deploy.ros2.neighbour_links` and
  :mod:`~omniform.deploy.ros2.watchdog`: the graph neighbours' broadcasts, the stop rules and the
  status;
* :mod:`~omniform.deploy.ros2.team_view` and :mod:`~omniform.deploy.ros2.rewire`: teammates that
  die (declared on a neighbour's silence or a neighbour's ``dead`` broadcast), the hold, and the
  law on the reduced graph.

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

import math
from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.control.gains import LoopTiming
from omniform.control.reference import cumulative_length, squeezes
from omniform.core.parts import RobotLaw
from omniform.core.registry import make_robot_law
from omniform.core.types import RobotObservation
from omniform.deploy.ros2 import rewire, watchdog
from omniform.deploy.ros2.agent_params import reported
from omniform.deploy.ros2.agent_settings import AgentSettings, Warning_, centroid_source
from omniform.deploy.ros2.command_limit import CommandLimit
from omniform.deploy.ros2.control_loop import ControlLoop
from omniform.deploy.ros2.input_check import MAX_COORD, odom_jump, odom_problem, scan_problem
from omniform.deploy.ros2.link_faults import LinkFaults
from omniform.deploy.ros2.motion import MotionRelay, OwnOdometry
from omniform.deploy.ros2.neighbour_links import NeighbourLinks
from omniform.deploy.ros2.sampled import graph_diameter
from omniform.deploy.ros2.scan_view import ScanView
from omniform.deploy.ros2.team_view import TeamView
from omniform.deploy.ros2.teammate_inputs import TeammateInputs
from omniform.formation.graph import neighbour_table
from omniform.perception import LidarConfig, compile_scan_perception
from omniform.simulation.compile import planned_reference_path
from omniform.simulation.sensors.lidar_sensing import lidar_config

__all__ = ["AgentCore"]


class AgentCore(TeammateInputs):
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
        scan_t: time of the last usable scan (s); start_t: time of the first command (None before).
        scan_heard, odom_heard: stamps of the latest scan and odometry message, usable or not (s).
        limit: the speed and acceleration limits of every command it returns
            (:class:`~omniform.deploy.ros2.command_limit.CommandLimit`, the scenario's ``actuator``).
        faults: the fault of each input whose latest message was unusable (``input_check``), keyed
            ``scan``, ``odom``, ``neighbour <j>``; ignored: counts of relayed rows and centroid
            estimates that were ignored as malformed (they stop nothing).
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
        act = s.actuator
        self.limit = CommandLimit(float(act.max_speed), act.max_accel, self.control_period or lidar.period)
        # with a payload, the bounds it sets (status "payload", the read-only parameters; None without)
        rep = reported(s)
        self.payload_bounds: dict[str, float | None] | None = None if s.payload is None else {
            "formation_bound": round(rep["payload_formation_bound"], 6),
            "edge_bound": None if rep["payload_edge_bound"] < 0 else round(rep["payload_edge_bound"], 6),
            "max_accel": None if rep["payload_max_accel"] < 0 else rep["payload_max_accel"],
        }
        # the fault of each input's latest message ("scan", "odom", "neighbour j"), until a good one
        self.faults: dict[str, Warning_] = {}
        self.scan_heard = -np.inf  # stamp of the latest scan message, usable or not (s)
        self.odom_heard = -np.inf  # the same for odometry
        self.ignored = {"motion_rows": 0, "centroids": 0, "dead_rows": 0}
        # the scenario's comms loss and delay on what this agent hears (rehearsals on a clean network)
        self.link_faults = LinkFaults(s.comms, i, int(s.sim.seed))
        # who of the team is dead, and the graph (edges, weights) the survivors run on (rewire)
        self.team = TeamView(s, i, enabled=not self.is_dwa)
        self.graph = self.team.graph()
        self._now = -math.inf  # the latest time any callback told
        self.goal: list[tuple[float, float]] | None = None  # None: the scenario's goal
        self.set_lidar(lidar)  # builds the law
        self.neighbours = list(self.agent.neighbours)
        self.links = NeighbourLinks(self.neighbours)
        self.relink()
        self.scan_t = -np.inf
        self.start_t: float | None = None

    # --- the law -------------------------------------------------------------------------------

    def build_law(self) -> None:
        """The registered per-robot law for this robot (``core.registry.make_robot_law``), with the
        agent's centroid source, the current goal, the graph the team runs on (:attr:`graph`) and the
        formation gain ``control.gains`` decides for this agent's loop (:attr:`loop_period`). Its
        state starts from zero."""
        s = self.scenario
        c = s.controller
        ctrl: dict[str, Any] = {"centroid": self.centroid}
        if self.settings.sample_gain is not None:
            ctrl["fixes"] = c.fixes.model_copy(update={"sampled_gain": float(self.settings.sample_gain)})
        update: dict[str, Any] = {"controller": c.model_copy(update=ctrl)}
        # the simulators' plan for a team that senses by lidar, as an agent does (no squeeze turns)
        lidar_s = s.model_copy(update={"sensing": s.sensing.model_copy(update={"mode": "lidar"})})
        planned = None if self.goal is not None else planned_reference_path(lidar_s)
        if self.goal is not None:
            update["goal"] = s.goal.model_copy(update={"position": self.goal[0], "waypoints": None})
        elif planned is not None:
            way = planned[:, :2].tolist()
            update["goal"] = s.goal.model_copy(update={"position": None, "waypoints": way})
        if self.team.dead:  # the survivors' graph (rewire.apply); the desired positions stay
            edges = [list(e) for e in self.graph[0]]
            update["formation"] = s.formation.model_copy(update={"edges": edges, "weights": self.graph[1]})
        self.control_scenario = s.model_copy(update=update)
        self.path = np.asarray(self.control_scenario.goal.points, dtype=np.float64).reshape(-1, 2)
        law = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        if planned is not None and planned.shape[1] > 2 and hasattr(law, "follow"):
            law.follow(planned)  # with the formation's scale and rotation along it (planning.squeeze)
        self.scan.acquire = planned is None or not squeezes(planned)
        self.loop.set_law(law, float(cumulative_length(self.path)[-1]))

    @property
    def agent(self) -> RobotLaw:
        """The robot's law (``core.parts.RobotLaw``)."""
        return self.loop.law

    lidar = property(lambda self: self.scan.lidar, doc="The lidar's geometry and rate (LidarConfig).")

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
        70 ms late) made exp2's formation ring (RMSE 0.075 m against 0.012 m; docs/ros2.md). With
        the scenario's ``comms`` delay applied to what the agent hears (``link_faults``) the bound
        allows for it too (delay + jitter on top)."""
        late = float(self.scenario.comms.delay + self.scenario.comms.jitter) if self.link_faults.on else 0.0
        if self.control_period > 0 and self.broadcast:
            return self.control_period + float(self.settings.link_latency) + late
        return self.lidar.period + late

    @property
    def timing(self) -> LoopTiming:
        """The loop this agent closes, for ``control.gains`` (its :attr:`loop_period`)."""
        return LoopTiming(self.loop_period)

    def set_lidar(self, cfg: LidarConfig) -> None:
        """The lidar's geometry and rate (the node takes them from the first LaserScan, before any
        control step: the law is rebuilt for the scan period)."""
        self.scan.set_lidar(cfg)
        if self.control_period <= 0:
            self.limit.period = cfg.period
        self.build_law()

    def set_goal(self, points: list[tuple[float, float]]) -> None:
        """A new centroid goal point (world frame): the law restarts from zero state.

        Raises:
            ValueError: a coordinate that is not finite or beyond ``input_check.MAX_COORD``.
        """
        gx, gy = (float(v) for v in points[-1])
        if not (math.isfinite(gx) and math.isfinite(gy) and max(abs(gx), abs(gy)) <= MAX_COORD):
            raise ValueError(f"goal ({gx}, {gy}) must be finite and within {MAX_COORD:.0e} m")
        self.goal = [(float(points[-1][0]), float(points[-1][1]))]
        self.build_law()
        self.loop.restart_progress(self.scan_t if self.scan_t > -np.inf else 0.0)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) everything a scan runs, without touching the state,
        so the first real scan is answered in milliseconds instead of seconds."""
        compile_scan_perception(self.lidar)
        k = len(self.agent.neighbours)
        throwaway = make_robot_law(self.control_scenario, self.robot, timing=self.timing)
        z = np.zeros((k, 2))
        one = np.ones((1, 2))
        obs = RobotObservation(np.zeros(2), z, away=one, robots=one, estimate_nbr=z, v_dwa_nbr=z)
        throwaway.step(obs, self.dt)

    # --- inputs --------------------------------------------------------------------------------

    @property
    def odom_t(self) -> float:
        """Time of the latest odometry (s)."""
        return self.odom.t

    def on_odom(
        self, x: float, y: float, yaw: float, t: float, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0
    ) -> None:
        """Own odometry at time t: pose in the odometry frame, twist (vx, vy, wz) in the body frame.

        A message with a non-finite value, a stamp older than the last, or a pose the robot cannot
        have reached since the last accepted one (``input_check.jump_bound``) is not used: the
        ``odom_invalid`` / ``odom_jump`` fault stops the robot until a usable message arrives."""
        self._pump(t)
        values = tuple(float(v) for v in (x, y, yaw, vx, vy, wz))
        if math.isfinite(t):
            self.odom_heard = max(self.odom_heard, t)
        w = odom_problem(values, t, self.odom.t)
        if w is None and self.odom.pose is not None:
            w = self._jump(self.odom.to_world(*values[:3]), t)
        if w is not None:
            self.faults["odom"] = w
            return
        self.faults.pop("odom", None)
        self.odom.update(values[0], values[1], values[2], t, *values[3:])

    def _jump(self, pose: tuple[float, float, float], t: float) -> Warning_ | None:
        """``odom_jump`` if the world pose at t is farther from the last accepted one than the robot moves."""
        assert self.odom.pose is not None
        s = self.scenario
        dt = t - self.odom.t
        timeout = self.settings.odom_timeout
        return odom_jump(self.odom.pose, pose, dt, s.actuator, float(s.robot.wheel_base), timeout)

    def relink(self) -> None:
        """The rows of :attr:`neighbours` among :attr:`others` (after the neighbours changed)."""
        self._idx = [self.others.index(j) for j in self.neighbours]

    @property
    def now(self) -> float:
        """The latest time any input told (s)."""
        return self._now

    def silent(self, t: float) -> bool:
        """Whether this robot has failed by time t (``comms.failures``): its node publishes nothing."""
        return self.link_faults.dead(self.robot, t)

    def _pump(self, t: float) -> None:
        """The agent's clock reached t: held teammate messages that are due are handed over, and
        neighbours silent for ``neighbour_timeout`` are declared dead (``rewire.detect``)."""
        if math.isfinite(t):
            self._now = max(self._now, t)
        if self.link_faults.on:
            self.link_faults.release(self._now)
        if math.isfinite(self._now):
            rewire.detect(self, self._now)

    def motion_rows(self, t: float) -> np.ndarray:
        """(R, 7) the motion broadcast of this robot at time t (``motion.MotionRelay.rows``)."""
        return self.relay.rows(t, self.odom)

    # --- commands --------------------------------------------------------------------------------

    def on_scan(self, ranges: np.ndarray, t: float, now: float | None = None) -> np.ndarray:
        """Perceive one scan taken at time t and return the body-frame command (vx, vy) in m/s to
        publish at time ``now`` (default t), within the robot's limits (:attr:`limit`).

        Call :meth:`advance` after the command is sent. While unsafe (no odometry yet, a stale or
        faulty input, a lost or halted neighbour) the controller does not run and the command brakes
        toward zero at ``actuator.max_accel``. An unusable scan (``input_check.scan_problem``: no
        ranges, the wrong number, none usable, a stamp that is not finite or older than the last)
        is not perceived: it is the ``scan_invalid`` or ``blind`` fault until a usable one arrives.
        """
        now = t if now is None else now
        self._pump(now)
        try:
            a = np.asarray(ranges, dtype=np.float64)
        except (TypeError, ValueError):
            a = np.zeros(0)
        lidar = self.lidar
        w = scan_problem(a, lidar.beams, lidar.min_range, lidar.max_range)
        if w is None and not (math.isfinite(t) and t >= self.scan_t):
            w = Warning_(
                "scan_invalid", f"scan stamped {t} s, before the previous scan ({self.scan_t} s): stopped"
            )
        if w is not None:
            return self._scan_fault(t, w, now)
        self.faults.pop("scan", None)
        self.scan_t = t
        self.scan_heard = max(self.scan_heard, t)
        if self.odom.pose is None or t - self.odom.t > self.settings.odom_timeout:
            self.loop.stop()
            return self.limit.brake(now)
        x, y, yaw = self.odom.at(t)
        if self.start_t is None:
            self.start_t = t
            self.loop.best_t = t
            self.links.start(t)
        slot = self.path[-1] - self.offset_to_centre  # the robot's own goal slot (final goal + p*_i − p*_cen)
        margin = float(self.scenario.robots.radius) + 0.05  # the body radius + 5 cm
        self.scan.take(a, (x, y, yaw), self.relay.others_at(t), slot, margin)
        if self.halt_level(t) > 0:
            self.loop.stop()
            return self.limit.brake(now)
        u = self.loop.command(t, yaw, lambda: self._observation(t, x, y), force=True)
        assert u is not None
        return self.limit(u, now)

    def reject_scan(self, t: float, message: str, now: float | None = None) -> np.ndarray:
        """A scan stamped t that the node cannot even read (e.g. a LaserScan whose geometry is
        unusable, the first one included): the ``scan_invalid`` fault with ``message`` as its cause;
        returns the braking command (2,) to publish at ``now`` (default t)."""
        return self._scan_fault(t, Warning_("scan_invalid", message), now)

    def _scan_fault(self, t: float, w: Warning_, now: float | None) -> np.ndarray:
        if math.isfinite(t):
            self.scan_heard = max(self.scan_heard, t)
        self.faults["scan"] = w
        self.loop.stop()
        return self.limit.brake(t if now is None else now)

    def on_tick(self, t: float) -> np.ndarray | None:
        """Between scans: the body-frame command (vx, vy) at time t from the last scan moved by the
        odometry since it (own and, with ``broadcast_motion``, the teammates'), within the limits;
        while the robot is stopped and its last command was not zero, the next braking command;
        None when there is nothing new to send (ticks are off, no scan yet, a stopped robot already
        at zero — the watchdog sends the zeros — or the controller is already integrated past t)."""
        self._pump(t)
        if self.odom.pose is None or self.halt_level(t) > 0 or t - self.odom.t > self.settings.odom_timeout:
            return self.limit.brake(t) if self.limit.moving else None
        # a held observation exists only after a scan's command (and is dropped when the robot stops)
        if self.control_period <= 0 or self.loop.held is None:
            return None
        x, y, yaw = self.odom.at(t)
        u = self.loop.command(t, yaw, lambda: self._observation(t, x, y), force=False)
        return None if u is None else self.limit(u, t)

    def brake(self, t: float) -> np.ndarray:
        """The command (2,) of a stopped robot at time t: toward zero at ``actuator.max_accel``
        (``command_limit.CommandLimit.brake``); the node's watchdog publishes it while unsafe."""
        return self.limit.brake(t)

    def advance(self) -> None:
        """With ``control_rate`` 0, the law over the rest of the scan period now, after the command
        is out (``control_loop.ControlLoop.advance``)."""
        self.loop.advance(self.lidar.period)

    def _observation(self, t: float, x: float, y: float) -> RobotObservation:
        """The observation at time t: the last scan moved by the odometry since it."""
        rel, away = self.scan.moved(x, y, self.relay.others_at(t))
        seen = self.scan.valid
        # a stale or absent neighbour estimate is sent to the law as not seen
        links = self.links
        est_nbr = np.where(np.isfinite(links.centroid), links.centroid, self.agent.estimate)
        return RobotObservation(
            position=np.array([x, y]),
            rel=rel[self._idx].reshape(-1, 2),
            rel_valid=self.scan.valid[self._idx],
            away=away,
            robots=-rel[seen],
            robots_vel=self.relay.others_velocity(t)[seen],
            away_static=self.scan.away_static,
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
        self._pump(t)
        return watchdog.fault(self, t)

    def halt_level(self, t: float) -> int:
        """The halt level this robot broadcasts at time t (``watchdog.halt_level``)."""
        return watchdog.halt_level(self, t)

    def check(self, t: float) -> tuple[bool, list[Warning_]]:
        """(safe to move, active warnings) at time t (``watchdog.check``)."""
        self._pump(t)
        return watchdog.check(self, t)

    def status(self, t: float) -> dict[str, Any]:
        """The status object published as JSON on ``<ns>/status`` (``watchdog.status``)."""
        self._pump(t)
        return watchdog.status(self, t)
