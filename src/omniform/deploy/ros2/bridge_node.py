"""``omniform ros sim``: the bridge node that runs a scenario's world for ROS 2 agents.

The world is a :class:`~omniform.deploy.ros2.bridge_sim.BridgeSim`: the engines' episode stepper
with the scenario's lidar, the plant of its ``backend`` and the engines' scorer.

Publishes (robot i in namespace ``/<prefix>i``): ``/clock`` (rosgraph_msgs/Clock, sim time, at the
odometry rate), ``<ns>/scan`` (sensor_msgs/LaserScan, frame ``<ns>/laser``, at the scenario's
``sensing.lidar.rate_hz``), ``<ns>/odom`` (nav_msgs/Odometry in frame ``world``, child
``<ns>/base_link``: the plant's odometry, ground truth unless the backend simulates drift),
``/tf`` (tf2_msgs/TFMessage: ``<ns>/odom`` → ``<ns>/base_link`` for every robot, the odometry pose,
at the odometry rate), ``/tf_static`` (latched: ``world`` → ``<ns>/odom``, identity, and
``<ns>/base_link`` → ``<ns>/laser``, the scenario's ``sensing.lidar`` mount), ``/markers``
(visualization_msgs/MarkerArray) and ``/sim/status`` (std_msgs/String, JSON: running status, and the
run summary at the end). ``tf2_msgs`` has no PyPI wheel: ``make`` builds it into the environment
(``tf2_msgs_build.py``); without it the bridge runs without ``/tf`` and says so. Subscribes
``<ns>/cmd_vel`` (geometry_msgs/Twist, body frame) and ``<ns>/status`` (the agents' warnings,
collected into the summary, and their ``team`` entries: :mod:`~omniform.deploy.ros2.bridge_team`).
A robot of the scenario's ``comms.failures`` is dead from its ``at``: its commands are ignored
(its plant brakes it) and the lockstep waits for it no more.

Pacing: ``rate > 0`` runs the simulation at ``rate`` × real time; ``rate == 0`` is *lockstep*:
after each scan the bridge waits (in wall time, at most ``lockstep_timeout``) until every agent that
answered the previous scan has answered this one, and after each odometry tick (``/clock``) until
every agent that answered the previous tick has sent its ``motion`` broadcast of that time (the
omniform agent commands between scans on that tick, :mod:`omniform.deploy.ros2.agent_node`), at
most ``tick_timeout``; then it simulates on as fast as it can. Lockstep is deterministic up to
message timing and as fast as the agents; an agent that stops answering is dropped from the wait
(its robot then brakes when its command times out) and rejoins with its next answer
(:class:`~omniform.deploy.ros2.lockstep.Lockstep`).

A scan's answer is the agent's ``zeta`` stamped with the scan's time (the omniform agent publishes
it with the scan's command), or, from an agent that publishes no ``zeta`` (another controller),
its next ``cmd_vel``; ``scan_to_cmd_ms`` in the summary is the wall time from the scan's publication
to that answer.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from omniform.deploy.ros2 import msgs
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.bridge_stats import BridgeStats, run_summary
from omniform.deploy.ros2.bridge_team import TeamReport
from omniform.deploy.ros2.env import Spinner, ros_session
from omniform.deploy.ros2.lockstep import Lockstep
from omniform.deploy.ros2.markers import world_markers

log = logging.getLogger("omniform.ros.sim")

__all__ = ["BridgeOptions", "run_bridge"]


@dataclass
class BridgeOptions:
    """How the bridge runs.

    Attributes:
        prefix: robot namespaces are ``/<prefix><i>``; default ``robot``.
        rate: real-time factor (1 = real time); 0 = lockstep as fast as the agents.
        odom_rate: odometry, ``/clock`` and ``/tf`` publication rate in Hz; default 50.
        lockstep_timeout: wall seconds to wait for the agents' commands after a scan (lockstep).
        tick_timeout: wall seconds to wait for the agents' ``motion`` after an odometry tick (lockstep).
        wait_agents: wall seconds to wait at start until every robot's agent is connected
            (0 = start at once).
        subscribers: how many subscribers each robot's ``scan`` and ``odom`` must have before the run
            starts (the agent; 2 when a bag recorder listens too), so no message goes unheard.
        marker_period: sim seconds between MarkerArray messages (and live view frames).
        status_period: sim seconds between ``/sim/status`` messages.
        live_port: with a port, the bridge also streams its world to Foxglove's WebSocket protocol
            there (:class:`omniform.viz.live.LiveView`, docs/live.md; 0 picks a free port).
    """

    prefix: str = "robot"
    rate: float = 1.0
    odom_rate: float = 50.0
    lockstep_timeout: float = 1.0
    tick_timeout: float = 0.2
    wait_agents: float = 30.0
    subscribers: int = 1
    marker_period: float = 0.5
    status_period: float = 1.0
    live_port: int | None = None


class BridgeNode:
    """The bridge's ROS side: publishers, subscriptions and the paced loop around a :class:`BridgeSim`.

    Args:
        sim: the simulation to run.
        opts: how to run it.
        stop: set to end the run early (SIGINT / SIGTERM).
    """

    def __init__(self, sim: BridgeSim, opts: BridgeOptions, stop: threading.Event):
        self.sim = sim
        self.opts = opts
        self.stop = stop
        self.node = rclpy.create_node("omniform_bridge")
        n = sim.n
        self.ns = [f"/{opts.prefix}{i}" for i in range(n)]
        self.stats = BridgeStats.for_robots(n)
        self.lock = Lockstep(n, self.stats)
        self.team = TeamReport(sim)  # robots that die: comms.failures, the agents' declarations
        self.seen_codes: set[tuple[int, str]] = set()
        self._publishers()
        for i, s in enumerate(self.ns):
            node = self.node
            node.create_subscription(Twist, f"{s}/cmd_vel", lambda m, i=i: self._on_cmd(i, m), self.reliable)
            node.create_subscription(
                Vector3Stamped,
                f"{s}/zeta",
                lambda m, i=i: self.lock.on_zeta(i, msgs.nanoseconds(m.header.stamp)),
                self.reliable,
            )
            node.create_subscription(
                Float64MultiArray, f"{s}/motion", lambda m, i=i: self._on_motion(i, m), self.reliable
            )
            node.create_subscription(
                String, f"{s}/status", lambda m, i=i: self._on_status(i, m), self.reliable
            )
        self.spinner = Spinner(self.node)
        self.live = None
        if opts.live_port is not None:
            from omniform.experiments.outputs import scene_from_scenario
            from omniform.viz.live import LiveView

            self.live = LiveView(scene_from_scenario(sim.scenario), port=opts.live_port, speed=0)
            log.info("live view: %s", self.live.url)

    def _publishers(self) -> None:
        node = self.node
        self.reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # sensor streams keep a deep history: a reliable subscriber that falls behind for a moment (a
        # bag recorder on a loaded machine) then gets every message instead of losing the overwritten
        stream = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.pub_clock = node.create_publisher(Clock, "/clock", stream)
        self.pub_scan = [node.create_publisher(LaserScan, f"{s}/scan", stream) for s in self.ns]
        self.pub_odom = [node.create_publisher(Odometry, f"{s}/odom", stream) for s in self.ns]
        self.pub_markers = node.create_publisher(MarkerArray, "/markers", self.reliable)
        self.pub_status = node.create_publisher(String, "/sim/status", latched)
        self.pub_tf, self.tf_frames = _tf_publishers(node, self.ns, stream, latched, self.sim.lidar)
        if self.pub_tf is not None:
            self.stats.count("/tf_static")

    # --- subscriptions -----------------------------------------------------------------------

    def _on_cmd(self, i: int, m: Twist) -> None:
        now = time.perf_counter()
        with self.lock.cond:
            self.sim.set_command(i, m.linear.x, m.linear.y, m.angular.z)
            self.stats.count(f"{self.ns[i]}/cmd_vel")
            self.lock.on_cmd(i, now)

    def _on_motion(self, i: int, m: Float64MultiArray) -> None:
        # row 0 is the agent's own, stamped with the time of its tick
        if len(m.data) > 1:
            self.lock.on_motion(i, float(m.data[1]))

    def _on_status(self, i: int, m: String) -> None:
        try:
            d = json.loads(m.data)
        except ValueError:
            return
        if isinstance(d.get("c_f"), float | int) and isinstance(d.get("loop_period_s"), float | int):
            self.stats.gains[i] = (float(d["c_f"]), float(d["loop_period_s"]))
        with self.lock.cond:
            self.team.on_status(i, d.get("team"))
        for w in d.get("warnings", []):
            key = (i, str(w.get("code")))
            if key not in self.seen_codes:
                self.seen_codes.add(key)
                self.stats.events.append(
                    {
                        "robot": i,
                        "code": w.get("code"),
                        "message": w.get("message"),
                        "t": round(self.sim.t, 3),
                    }
                )

    # --- publishing ----------------------------------------------------------------------------

    def publish_odom(self, t: float) -> None:
        """``/clock``, every robot's odometry (twist in its body frame) and ``/tf`` at time t."""
        self.pub_clock.publish(Clock(clock=msgs.stamp(t)))
        p, v, yaw, wz = self.sim.odometry()
        for i in range(self.sim.n):
            self.pub_odom[i].publish(
                msgs.odom_message(p[i, 0], p[i, 1], yaw[i], *msgs.to_body(v[i], yaw[i]), wz[i], t, "world",
                                  f"{self.ns[i][1:]}/base_link")
            )  # fmt: skip
        self.stats.count("/clock")
        for s in self.ns:
            self.stats.count(f"{s}/odom")
        if self.pub_tf is not None:
            self.pub_tf.publish(msgs.tf_message(p, yaw, t, self.tf_frames))
            self.stats.count("/tf")

    def publish_scans(self, t: float) -> None:
        """Every robot's latest scan, stamped t; the lockstep then waits for the answers."""
        ranges = self.sim.scans.ranges
        with self.lock.cond:
            self.lock.scan_sent(msgs.nanoseconds(msgs.stamp(t)))
            for i in range(self.sim.n):
                self.pub_scan[i].publish(
                    msgs.scan_message(ranges[i], self.sim.lidar, t, f"{self.ns[i][1:]}/laser")
                )
                self.stats.count(f"{self.ns[i]}/scan")
            if self.opts.rate == 0:
                self.lock.wait_scan(self.opts.lockstep_timeout, self.stop)

    def publish_status(self, final: dict[str, Any] | None = None) -> None:
        d: dict[str, Any] = {"t": round(self.sim.t, 3), "status": self.sim.status}
        if final is not None:
            d["summary"] = final
        self.pub_status.publish(String(data=json.dumps(d)))
        self.stats.count("/sim/status")

    # --- the run -------------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Simulate to the end (or until ``stop``) and return the run summary."""
        sim, opts, stats = self.sim, self.opts, self.stats
        sim.warm_up()  # while the agents connect
        _wait_for_agents(self.node, self.ns, opts.wait_agents, self.stop, opts.subscribers)
        odom_every = max(1, round(1.0 / (opts.odom_rate * sim.dt)))
        next_marker = next_status = 0.0
        scanned_once = False
        stats.wall_start = time.perf_counter()
        while not sim.done and not self.stop.is_set():
            t = sim.t
            scanned = sim.observe()
            if sim.step_index % odom_every == 0:
                self.lock.tick_sent(t)
                self.publish_odom(t)
                if opts.rate > 0:
                    stats.lag.append(time.perf_counter() - (stats.wall_start + t / opts.rate))
                else:
                    self.lock.wait_tick(opts.tick_timeout, self.stop)
            if scanned:
                self.publish_scans(t)
                scanned_once = True
            if t >= next_marker - 1e-9:
                next_marker += opts.marker_period
                scans = sim.scans.ranges if scanned_once else None
                self.pub_markers.publish(world_markers(sim, scans, lifetime=2 * opts.marker_period))
                stats.count("/markers")
                if self.live is not None:
                    self.live.publish(sim.stepper)
            if t >= next_status - 1e-9:
                next_status += opts.status_period
                self.publish_status()
            for i in self.team.due(t):  # a robot dies: its commands are ignored, no lockstep waits
                self.lock.retire(i)
            with self.lock.cond:
                sim.act()
                self.team.on_step(sim.t, np.hypot(sim.velocity[:, 0], sim.velocity[:, 1]))
            if opts.rate > 0:
                ahead = stats.wall_start + sim.t / opts.rate - time.perf_counter()
                if ahead > 0:
                    self.stop.wait(ahead)
        return self._finish()

    def _finish(self) -> dict[str, Any]:
        sim, stats = self.sim, self.stats
        stats.wall_end = time.perf_counter()
        stats.sim_end = sim.t
        self.publish_odom(sim.t)
        summary = run_summary(
            sim, stats, self.opts.rate, self.opts.odom_rate, interrupted=self.stop.is_set(), team=self.team
        )
        self.publish_status(summary)
        # every reliable message acknowledged by its subscribers before the node dies
        tf = [self.pub_tf] if self.pub_tf is not None else []
        for pub in (*self.pub_scan, *self.pub_odom, self.pub_clock, self.pub_markers, *tf):
            pub.wait_for_all_acked(Duration(seconds=1.0))
        time.sleep(0.2)  # the latched summary goes out too
        return summary

    def close(self) -> None:
        if self.live is not None:
            self.live.close()
        self.spinner.close()
        self.node.destroy_node()


def run_bridge(sim: BridgeSim, opts: BridgeOptions, summary_path: str | None = None) -> dict[str, Any]:
    """Run the scenario to its end (or SIGINT/SIGTERM) and return the summary object.

    The summary has the SPEC §4 keys (one episode) plus ``ros``: the bridge's measurements.
    """
    with ros_session() as stop:
        bridge: BridgeNode | None = None
        try:
            bridge = BridgeNode(sim, opts, stop)
            summary = bridge.run()
            if summary_path:
                with open(summary_path, "w") as f:
                    json.dump(summary, f)
            return summary
        finally:
            if bridge is not None:
                bridge.close()


def _tf_publishers(
    node: Any, ns: list[str], qos: Any, latched: Any, lidar: Any
) -> tuple[Any, list[tuple[str, str]]]:
    """The ``/tf`` publisher and its (parent, child) frame pairs; publishes ``/tf_static`` once
    (``lidar``: the :class:`~omniform.perception.LidarConfig` whose mount is ``base_link`` → ``laser``).

    Returns (None, []) when ``tf2_msgs`` is not installed (the bridge then publishes no TF)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        log.warning(
            "no /tf: tf2_msgs is not installed "
            "(make tf2-msgs, or python -m omniform.deploy.ros2.tf2_msgs_build)"
        )
        return None, []
    robots = [s[1:] for s in ns]
    mount = (float(lidar.mount_offset[0]), float(lidar.mount_offset[1]), float(lidar.mount_yaw))
    static = [("world", f"{r}/odom", (0.0, 0.0, 0.0)) for r in robots]
    static += [(f"{r}/base_link", f"{r}/laser", mount) for r in robots]
    # latched like tf2's static broadcaster: a listener that starts later still gets it
    node.create_publisher(TFMessage, "/tf_static", latched).publish(msgs.static_tf_message(static, 0.0))
    return node.create_publisher(TFMessage, "/tf", qos), [(f"{r}/odom", f"{r}/base_link") for r in robots]


def _wait_for_agents(
    node: Any, ns: list[str], timeout: float, stop: threading.Event, subscribers: int = 1
) -> None:
    """Wait until every robot's scan and odom have ``subscribers`` subscribers and its cmd_vel a
    publisher (or timeout)."""
    if timeout <= 0:
        return
    end = time.monotonic() + timeout
    while time.monotonic() < end and not stop.is_set():
        missing = [
            s
            for s in ns
            if node.count_subscribers(f"{s}/scan") < subscribers
            or node.count_subscribers(f"{s}/odom") < subscribers
            or node.count_publishers(f"{s}/cmd_vel") < 1
        ]
        if not missing:
            stop.wait(0.3)  # discovery of the remaining endpoints (odom, status) settles
            return
        stop.wait(0.05)
    log.warning("starting without agents for %s after %.0f s", ", ".join(missing), timeout)
