"""``omniform ros agent``: one robot's controller as a ROS 2 node (namespace ``/<prefix><i>``).

Subscribes ``scan`` (sensor_msgs/LaserScan), ``odom`` (nav_msgs/Odometry), ``goal``
(geometry_msgs/PoseStamped, frame ``world``: replaces the scenario's goal) and every graph
neighbour j's ``/<prefix><j>/zeta`` (geometry_msgs/Vector3Stamped: x, y = ζ_j, z = its halt
level; with the consensus centroid also ``/<prefix><j>/centroid``, geometry_msgs/PointStamped) and
``/<prefix><j>/motion`` (std_msgs/Float64MultiArray, rows ``robot, t, x, y, yaw, vx, vy``: j's
odometry pose and world velocity, and the newest rows j heard of the other robots) and
``/<prefix><j>/dead`` (std_msgs/Float64MultiArray, rows ``robot, t, by``: the robots j knows dead,
:mod:`~omniform.deploy.ros2.team_view`). After a teammate's death the graph neighbours change
(:mod:`~omniform.deploy.ros2.rewire`): the node then subscribes the new neighbours' topics too.
Publishes ``cmd_vel`` (geometry_msgs/Twist, body frame), ``zeta``, ``motion``, ``dead`` (when it
knows of a death: at once on news, then at the watchdog rate), ``centroid``
(consensus), ``dwa_velocity`` (``controller.type: dwa``: geometry_msgs/Vector3Stamped, its DWA
velocity for the neighbours' agreement term, which it subscribes from its graph neighbours) and
``status`` (std_msgs/String, JSON: state, warnings, latency).

The command is computed in the scan callback (:class:`omniform.deploy.ros2.core.AgentCore`) and
published at once, and between scans by a timer at ``control_rate`` from the last scan moved by the
odometry (own and relayed); that timer also publishes ``zeta`` and ``motion``. Every command keeps
the scenario's ``actuator.max_speed`` and ``max_accel`` (:mod:`~omniform.deploy.ros2.command_limit`).
While an input is stale or unusable (:mod:`~omniform.deploy.ros2.input_check`) or a neighbour is
lost or halted, the ticks and a watchdog timer publish a command that brakes to zero at
``max_accel``; on shutdown the node brakes the same way and sends a last zero command. No message
content makes the node exit: bad input is a warning in ``status``. ``scan`` and ``odom`` are
subscribed best effort (the sensor-data QoS of drivers), the rest reliable. ROS parameters
(``--ros-args -p name:=value``, :mod:`omniform.deploy.ros2.agent_params`) override the settings:
``centroid``, ``scan_timeout``, ``odom_timeout``, ``neighbour_timeout``, ``prior``, ``odom_origin``
([x, y, yaw]), ``shroud_radius`` and ``lidar_mount`` ([x, y, yaw]; both default to the scenario's
``sensing.lidar``), ``sample_gain``, ``control_rate`` (Hz, 0: a command per scan only),
``broadcast_motion`` (``""``: the scenario's ``sensing.perception.broadcast_motion``, or ``true`` /
``false``), ``motion_timeout`` (s), ``link_latency`` (s, the delay the formation gain bound allows
for), ``watchdog_rate`` (Hz), ``status_rate`` (Hz).

A robot whose scenario fails it (``comms.failures``, a rehearsal on the bridge) publishes nothing
from its ``at`` on, as a computer that died (:meth:`AgentCore.silent`).

Before it subscribes to anything the node compiles (or loads from numba's cache) every compiled
function a scan runs (:meth:`AgentCore.warm_up`), so the first scans are answered in the same time as
the later ones. Per scan it measures the latency (callback entry to ``cmd_vel`` published,
including a wait for the scan's odometry), the same less that wait (``compute_ms``), and the
process's CPU time spent on the scan (``cpu_ms``, ``time.process_time``, which also counts the
middleware's threads meanwhile): less sensitive than wall-clock times to other processes that share
the machine.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray, String

from omniform.config import Scenario
from omniform.deploy.ros2 import agent_params, msgs
from omniform.deploy.ros2.agent_io import ScanTimer, dead_message, lidar_from_scan, motion_message
from omniform.deploy.ros2.core import AgentCore
from omniform.deploy.ros2.env import ros_session
from omniform.deploy.ros2.motion import MOTION_FIELDS

log = logging.getLogger("omniform.ros.agent")

__all__ = ["AgentNode", "run_agent"]

#: wall seconds a scan may wait for the odometry of its own time
MAX_ODOM_WAIT = 0.1
#: s a neighbour's ζ stamp may lie ahead of this node's clock and still count as its time heard
#: (clocks a little apart); a stamp further ahead would keep a dead neighbour "heard" for that long
MAX_STAMP_AHEAD = 0.5


class AgentNode:
    """Robot ``robot``'s node around an :class:`AgentCore` (see the module docstring).

    Raises:
        ValueError: a parameter of the wrong kind or out of range (naming it), or a bad setting.
    """

    def __init__(self, scenario: Scenario, robot: int, prefix: str, sim_time: bool):
        self.scenario = scenario
        self.prefix = prefix
        override = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if sim_time else []
        self.node = node = rclpy.create_node(
            "omniform_agent", namespace=f"/{prefix}{robot}", parameter_overrides=override
        )
        # dynamic typing: the values are checked (with the parameter's name) by agent_params.parse
        any_type = ParameterDescriptor(dynamic_typing=True)
        for k, v in agent_params.defaults(scenario).items():
            node.declare_parameter(k, v, any_type)
        for k, v in agent_params.reported(scenario).items():  # what the payload asks, read-only
            node.declare_parameter(k, v, ParameterDescriptor(read_only=True))
        self.settings, self.params = agent_params.parse(robot, lambda k: node.get_parameter(k).value)
        self.core = AgentCore(scenario, self.settings)
        w0 = time.perf_counter()
        self.core.warm_up()  # before the subscriptions exist, so the bridge waits for a ready agent
        self.warm_up_s = time.perf_counter() - w0
        self.lock = threading.Lock()
        self.timer = ScanTimer()
        # commands: at scans; tick_commands: between scans (also braking ones); zero_commands: the
        # watchdog's, a rejected scan's and the shutdown's (braking toward zero, then zero)
        self.counts = dict.fromkeys(
            (
                "scans",
                "commands",
                "tick_commands",
                "zero_commands",
                "zeta_sent",
                "motion_sent",
                "dead_sent",
                "waited_for_odom",
            ),
            0,
        )
        self.last_warn: list[str] = []
        self.lidar_set = False
        # a scan waits (briefly) for the odometry of its own time: scans and odometry come on separate
        # topics and the executor may serve a scan before the odometry messages queued ahead of it
        # (ranges, stamp, arrival perf_counter, CPU and wall s spent on it in its own callback)
        self.pending: list[tuple[np.ndarray, float, float, float, float]] = []
        # the odometry period: the smallest of the recent stamp gaps, since the depth-1 odometry queue
        # skips samples whenever the node was busy (a gap of several periods)
        self.odom_gaps: deque[float] = deque([0.02], maxlen=25)
        self._publishers()
        self._subscriptions()
        self._timers()

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds * 1e-9)

    # --- set-up --------------------------------------------------------------------------------

    def _publishers(self) -> None:
        node = self.node
        self.qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # odometry: only the newest pose counts. The executor takes one message per subscription per
        # wait, so a backlog (a burst from a lockstep simulator, or a node that was busy) would make a
        # scan wait for the backlog to be taken one by one before its own odometry is reached
        self.qos_odom = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        # scan and odometry come from drivers, which publish BEST_EFFORT (the sensor-data profile):
        # a RELIABLE subscription would not match them. A best-effort subscription matches both
        # kinds of publisher (the bridge's are reliable)
        self.qos_scan = qos_profile_sensor_data  # best effort, keep last 5, volatile
        self.qos_odom_in = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.pub_cmd = node.create_publisher(Twist, "cmd_vel", self.qos)
        self.pub_zeta = node.create_publisher(Vector3Stamped, "zeta", self.qos)
        self.pub_status = node.create_publisher(String, "status", self.qos)
        # the motion broadcast: only the newest rows matter, a lagging subscriber loses nothing by skipping
        self.pub_motion = node.create_publisher(Float64MultiArray, "motion", self.qos_odom)
        # the robots this one knows dead (team_view): sent on news and at the watchdog rate
        self.pub_dead = node.create_publisher(Float64MultiArray, "dead", self.qos)
        self.dead_version = 0
        consensus = self.core.centroid == "consensus"
        self.pub_centroid = node.create_publisher(PointStamped, "centroid", self.qos) if consensus else None
        # controller.type dwa: the DWA velocity for the neighbours' agreement term
        self.pub_dwa = (
            node.create_publisher(Vector3Stamped, "dwa_velocity", self.qos) if self.core.is_dwa else None
        )

    def _subscriptions(self) -> None:
        node, qos = self.node, self.qos
        # odometry first: the executor serves ready subscriptions in creation order, so an odometry
        # message queued with a scan is taken first and the scan need not wait for it
        node.create_subscription(Odometry, "odom", self._on_odom, self.qos_odom_in)
        node.create_subscription(LaserScan, "scan", self._on_scan, self.qos_scan)
        node.create_subscription(PoseStamped, "goal", self._on_goal, qos)
        self.subscribed: set[int] = set()
        self._follow_neighbours()

    def _follow_neighbours(self) -> None:
        """Subscribe every graph neighbour's broadcasts not subscribed yet (at start, and after a
        rewiring added neighbours; ``lock`` held or no callbacks yet)."""
        node, qos, core, p = self.node, self.qos, self.core, self.prefix
        for j in core.neighbours:
            if j in self.subscribed:
                continue
            self.subscribed.add(j)
            node.create_subscription(Vector3Stamped, f"/{p}{j}/zeta", lambda m, j=j: self._on_zeta(j, m), qos)
            node.create_subscription(
                Float64MultiArray, f"/{p}{j}/motion", lambda m, j=j: self._on_motion(j, m), self.qos_odom
            )
            node.create_subscription(
                Float64MultiArray, f"/{p}{j}/dead", lambda m, j=j: self._on_dead(j, m), qos
            )
            if core.is_dwa:
                node.create_subscription(
                    Vector3Stamped,
                    f"/{p}{j}/dwa_velocity",
                    lambda m, j=j: self._with_lock(core.on_neighbour_dwa, j, m.vector.x, m.vector.y),
                    qos,
                )
            if core.centroid == "consensus":
                node.create_subscription(
                    PointStamped, f"/{p}{j}/centroid",
                    lambda m, j=j: self._with_lock(core.on_neighbour_centroid, j, m.point.x, m.point.y), qos,
                )  # fmt: skip

    def _timers(self) -> None:
        # the tick: between-scan commands at control_rate, and the motion broadcast (50 Hz if ticks are off)
        self.node.create_timer(1.0 / (self.settings.control_rate or 50.0), self._tick)
        self.node.create_timer(1.0 / self.params.watchdog_rate, self._watchdog)
        self.node.create_timer(1.0 / self.params.status_rate, self._status_tick)

    def _with_lock(self, fn: Any, *args: Any) -> None:
        with self.lock:
            fn(*args)

    # --- publishing ----------------------------------------------------------------------------

    def publish_status(self, t: float) -> None:
        d = self.core.status(t)
        d.update(self.timer.figures(3))
        d["counts"] = dict(self.counts)
        d["centroid_source"] = self.core.centroid
        self.pub_status.publish(String(data=json.dumps(d)))
        for w in d["warnings"]:
            if w["code"] not in self.last_warn:
                self.node.get_logger().warning(w["message"])
        self.last_warn[:] = [w["code"] for w in d["warnings"]]

    def publish_zeta(self, t: float) -> int:
        """ζ_i with the halt level (and the DWA velocity) at time t; returns the level."""
        core = self.core
        z = msgs.vector_stamped(float(core.zeta[0]), float(core.zeta[1]), t, "world")
        level = core.halt_level(t)
        z.vector.z = float(level)  # 0 moving, else hops to the robot that stopped first
        self.pub_zeta.publish(z)
        self.counts["zeta_sent"] += 1
        v = core.v_dwa
        if self.pub_dwa is not None and v is not None:
            self.pub_dwa.publish(msgs.vector_stamped(float(v[0]), float(v[1]), t, "world"))
        return level

    def publish_dead(self, again: bool = False) -> None:
        """The robots this one knows dead, when that changed (or ``again``: the periodic repeat that
        reaches a late or lossy listener); nothing while it knows of none. Then subscribe the
        neighbours a rewiring added (``lock`` held)."""
        team = self.core.team
        if team.dead and (again or team.version != self.dead_version):
            self.dead_version = team.version
            self.pub_dead.publish(dead_message(team.rows()))
            self.counts["dead_sent"] += 1
        self._follow_neighbours()

    def publish_centroid(self, t: float) -> None:
        est = self.core.centroid_estimate()
        if self.pub_centroid is not None and est is not None:
            pc = PointStamped()
            pc.header.stamp = msgs.stamp(t)
            pc.header.frame_id = "world"
            pc.point = msgs.point(*est)
            self.pub_centroid.publish(pc)

    # --- scans and odometry --------------------------------------------------------------------

    def _process(self) -> None:
        """Answer the waiting scan: perceive, command, broadcast (``lock`` held)."""
        c0, w0 = time.process_time(), time.perf_counter()
        ranges, t, t0, c_spent, w_spent = self.pending.pop()
        u = self.core.on_scan(ranges, t, self.now())
        self.pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
        self.timer.record(t0, w0, c0, w_spent, c_spent)
        self.counts["scans"] += 1
        self.counts["commands"] += 1
        if self.publish_zeta(t) == 1:
            self.node.get_logger().warning(f"stopped at t = {t:.2f} s: {self.core.fault(t)}")
        self.publish_centroid(t)
        self.core.advance()  # the controller state over the scan period, after the command is out

    def _odom_caught_up(self) -> bool:
        return bool(self.pending) and self.core.odom_t >= self.pending[-1][1] - 1.01 * min(self.odom_gaps)

    def _on_scan(self, m: LaserScan) -> None:
        t0 = time.perf_counter()
        c0 = time.process_time()
        with self.lock:
            core = self.core
            if core.silent(self.now()):
                return
            if not self.lidar_set:
                try:
                    lidar = lidar_from_scan(m, self.params.shroud_radius, self.params.lidar_mount)
                except ValueError as e:  # the lidar geometry comes from the first usable scan
                    u = core.reject_scan(msgs.seconds(m.header.stamp), f"{e}: stopped", self.now())
                    self.pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
                    self.counts["zero_commands"] += 1
                    return
                core.set_lidar(lidar)
                self.lidar_set = True
            # a scan with another number of ranges is answered too: the core brakes (scan_invalid)
            ranges = np.asarray(m.ranges, dtype=np.float64)
            if self.pending:
                self._process()  # an older scan still waiting is answered first, never dropped
            self.pending.append(
                (ranges, msgs.seconds(m.header.stamp), t0, time.process_time() - c0, time.perf_counter() - t0)
            )
            if self._odom_caught_up():
                self._process()
            else:
                self.counts["waited_for_odom"] += 1

    def _on_odom(self, m: Odometry) -> None:
        p = m.pose.pose
        o = p.orientation
        v = m.twist.twist
        with self.lock:
            stamp = msgs.seconds(m.header.stamp)
            if 0.0 < stamp - self.core.odom_t < 1.0:
                self.odom_gaps.append(stamp - self.core.odom_t)
            yaw = msgs.quat_to_yaw(o.x, o.y, o.z, o.w)
            self.core.on_odom(p.position.x, p.position.y, yaw, stamp, v.linear.x, v.linear.y, v.angular.z)
            if self._odom_caught_up():
                self._process()

    def _on_goal(self, m: PoseStamped) -> None:
        if m.header.frame_id not in ("", "world"):
            self.node.get_logger().error(f"goal in frame {m.header.frame_id!r} ignored: give it in 'world'")
            return
        with self.lock:
            try:
                self.core.set_goal([(m.pose.position.x, m.pose.position.y)])
            except ValueError as e:
                self.node.get_logger().error(f"goal ignored: {e}")
                return
        self.node.get_logger().info(f"new goal ({m.pose.position.x:.2f}, {m.pose.position.y:.2f})")

    def _on_zeta(self, j: int, m: Vector3Stamped) -> None:
        with self.lock:
            # the later of arrival and send time: under a busy sim clock the arrival time can lag
            # the scans it is compared with, and across robots the sender's clock can lag ours
            now = self.now()
            t = max(now, min(msgs.seconds(m.header.stamp), now + MAX_STAMP_AHEAD))
            self.core.on_neighbour_zeta(j, m.vector.x, m.vector.y, t, m.vector.z)

    def _on_motion(self, j: int, m: Float64MultiArray) -> None:
        data = np.asarray(m.data, dtype=np.float64)
        if data.size % len(MOTION_FIELDS):
            self.node.get_logger().error(
                f"motion message from robot {j} has {data.size} values, "
                f"not rows of {len(MOTION_FIELDS)}; ignored",
                throttle_duration_sec=5.0,
            )
        with self.lock:  # the core ignores (and counts) what it cannot use
            self.core.on_motion(data, self.now())

    def _on_dead(self, j: int, m: Float64MultiArray) -> None:
        with self.lock:  # the core ignores (and counts) rows it cannot use
            self.core.on_neighbour_dead(j, np.asarray(m.data, dtype=np.float64), self.now())
            if not self.core.silent(self.now()):
                self.publish_dead()  # news goes on at once

    # --- timers --------------------------------------------------------------------------------

    def _tick(self) -> None:
        t = self.now()
        with self.lock:
            if self.core.silent(t):
                return  # comms.failures: this robot is dead, it sends nothing
            if not self.pending:  # a scan waiting for its odometry is answered by _on_odom
                u = self.core.on_tick(t)
                if u is not None:
                    self.pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
                    self.counts["tick_commands"] += 1
                    self.publish_zeta(t)
            rows = self.core.motion_rows(t)
            if rows.shape[0]:
                self.pub_motion.publish(motion_message(rows))
                self.counts["motion_sent"] += 1
            self.publish_dead()

    def _watchdog(self) -> None:
        t = self.now()
        with self.lock:
            if self.core.silent(t):
                return
            self.publish_dead(again=True)
            if self.pending and time.perf_counter() - self.pending[-1][2] > MAX_ODOM_WAIT:
                self._process()  # its odometry did not come: answer with what there is (may be a stop)
            safe, _ = self.core.check(t)
            if not safe:
                u = self.core.brake(t)  # toward zero at the acceleration limit
                self.pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
                self.counts["zero_commands"] += 1

    def _brake_to_zero(self) -> None:
        """On the way out: brake at the acceleration limit in 20 ms steps of wall time (the
        simulated clock may have stopped with the bridge), at most the time a stop from top speed
        takes (``lock`` held; no callbacks run meanwhile)."""
        limit = self.core.limit
        t0 = limit.t if limit.t is not None else 0.0
        w0 = time.perf_counter()
        while limit.moving and time.perf_counter() - w0 <= limit.stopping_time() + 0.1:
            time.sleep(0.02)
            u = limit.brake(t0 + time.perf_counter() - w0)
            self.pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
            self.counts["zero_commands"] += 1

    def _status_tick(self) -> None:
        with self.lock:
            if not self.core.silent(self.now()):
                self.publish_status(self.now())

    # --- the run -------------------------------------------------------------------------------

    def spin(self, stop: threading.Event) -> dict[str, Any]:
        """Serve callbacks until ``stop``; send a last zero command; return the node's statistics."""
        core = self.core
        self.node.get_logger().info(
            f"robot {core.robot}: {self.scenario.controller.type}, neighbours {core.neighbours}, centroid "
            f"{core.centroid}, control {self.settings.control_rate:g} Hz, motion broadcast {core.broadcast}, "
            f"c_f {core.agent.c_f:.3g} (ready in {self.warm_up_s:.1f} s)"
        )
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(self.node, timeout_sec=0.05)
        with self.lock:
            if not core.silent(self.now()):  # a robot that failed (comms.failures) stays silent
                self._brake_to_zero()
                self.pub_cmd.publish(msgs.twist(0.0, 0.0))  # never leave a moving command behind
                self.counts["zero_commands"] += 1
                self.publish_status(self.now())
        time.sleep(0.05)
        return {
            "robot": core.robot,
            "warm_up_s": round(self.warm_up_s, 3),
            **self.timer.figures(),
            "first_scan_ms": self.timer.first_ms,
            "counts": self.counts,
            "warnings_at_exit": self.last_warn,
        }


def run_agent(
    scenario: Scenario,
    robot: int,
    prefix: str = "robot",
    sim_time: bool = False,
    ros_args: list[str] | None = None,
    stats_path: str | None = None,
) -> dict[str, Any]:
    """Run robot ``robot``'s node until SIGINT/SIGTERM; returns its final statistics.

    Raises:
        ValueError: the robot does not exist, or a parameter or setting is invalid (naming it).
    """
    if not 0 <= robot < scenario.n_robots:
        raise ValueError(
            f"--robot {robot} does not exist: the scenario has robots 0..{scenario.n_robots - 1}"
        )
    with ros_session(["omniform", *(ros_args or [])]) as stop:
        agent: AgentNode | None = None
        try:
            agent = AgentNode(scenario, robot, prefix, sim_time)
            stats = agent.spin(stop)
            if stats_path:
                with open(stats_path, "w") as f:
                    json.dump(stats, f)
            return stats
        finally:
            if agent is not None:
                agent.node.destroy_node()
