"""``omniform ros sim``: the bridge node that runs a scenario's 2D world for ROS 2 agents.

Publishes (robot i in namespace ``/<prefix>i``): ``/clock`` (rosgraph_msgs/Clock, sim time, at the
odometry rate), ``<ns>/scan`` (sensor_msgs/LaserScan, frame ``<ns>/laser``, at the lidar rate),
``<ns>/odom`` (nav_msgs/Odometry, ground truth in frame ``world``, child ``<ns>/base_link``),
``/tf`` (tf2_msgs/TFMessage: ``<ns>/odom`` → ``<ns>/base_link`` for every robot, the odometry pose,
at the odometry rate), ``/tf_static`` (latched: ``world`` → ``<ns>/odom``, identity, and
``<ns>/base_link`` → ``<ns>/laser``, identity: the simulated lidar sits at the body centre),
``/markers`` (visualization_msgs/MarkerArray) and ``/sim/status`` (std_msgs/String, JSON: running
status, and the run summary at the end). ``tf2_msgs`` has no PyPI wheel: ``make`` builds it into the
environment (``tf2_msgs_build.py``); without it the bridge runs without ``/tf`` and says so.
Subscribes ``<ns>/cmd_vel`` (geometry_msgs/Twist, body frame) and ``<ns>/status`` (the agents'
warnings, collected into the summary).

Pacing: ``rate > 0`` runs the simulation at ``rate`` × real time; ``rate == 0`` is *lockstep*:
after each scan the bridge waits (in wall time, at most ``lockstep_timeout``) until every agent that
answered the previous scan has answered this one, and after each odometry tick (``/clock``) until
every agent that answered the previous tick has sent its ``motion`` broadcast of that time (the
omniform agent commands between scans on that tick, :mod:`omniform.deploy.ros2.agent_node`), at
most ``tick_timeout``; then it simulates on as fast as it can. Lockstep is deterministic up to
message timing and as fast as the agents; an agent that stops answering is dropped from the wait
(its robot then brakes when its command times out) and rejoins with its next answer.

A scan's answer is the agent's ``zeta`` stamped with the scan's time (the omniform agent publishes
it with the scan's command), or, from an agent that publishes no ``zeta`` (another controller),
its next ``cmd_vel``; ``scan_to_cmd_ms`` in the summary is the wall time from the scan's publication
to that answer.
"""

from __future__ import annotations

import json
import logging
import math
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from omniform.deploy.ros2.env import Spinner
from omniform.deploy.ros2.simcore import SimCore

log = logging.getLogger("omniform.ros.sim")

__all__ = ["BridgeOptions", "run_bridge"]


@dataclass
class BridgeOptions:
    """How the bridge runs.

    Attributes:
        prefix: robot namespaces are ``/<prefix><i>``; default ``robot``.
        rate: real-time factor (1 = real time); 0 = lockstep as fast as the agents.
        lockstep_timeout: wall seconds to wait for the agents' commands after a scan (lockstep).
        tick_timeout: wall seconds to wait for the agents' ``motion`` after an odometry tick (lockstep).
        wait_agents: wall seconds to wait at start until every robot's agent is connected
            (0 = start at once).
        subscribers: how many subscribers each robot's ``scan`` and ``odom`` must have before the run
            starts (the agent; 2 when a bag recorder listens too), so no message goes unheard.
        marker_period: sim seconds between MarkerArray messages.
        status_period: sim seconds between ``/sim/status`` messages.
    """

    prefix: str = "robot"
    rate: float = 1.0
    lockstep_timeout: float = 1.0
    tick_timeout: float = 0.2
    wait_agents: float = 30.0
    subscribers: int = 1
    marker_period: float = 0.5
    status_period: float = 1.0


@dataclass
class BridgeStats:
    """What the bridge measured (wall-clock figures in s)."""

    wall_start: float = 0.0
    wall_end: float = 0.0
    sim_end: float = 0.0
    scan_latency: list[list[float]] = field(default_factory=list)  # per robot: scan publish → answer
    lag: list[float] = field(default_factory=list)  # per odometry tick: wall behind schedule
    counts: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)  # per robot: scans not answered in lockstep
    ticks_missed: list[int] = field(default_factory=list)  # per robot: ticks not answered in lockstep

    def count(self, topic: str, n: int = 1) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + n

    def summary(self, rate: float, odom_period: float) -> dict[str, Any]:
        wall = max(self.wall_end - self.wall_start, 1e-9)
        lat = [np.asarray(x) * 1e3 for x in self.scan_latency]
        allv = np.concatenate(lat) if lat and any(len(x) for x in lat) else np.zeros(0)
        lag = np.asarray(self.lag)

        def q(a: np.ndarray, p: float) -> float | None:
            return round(float(np.percentile(a, p)), 3) if a.size else None

        return {
            "sim_time_s": round(self.sim_end, 3),
            "wall_time_s": round(wall, 3),
            "real_time_factor": round(self.sim_end / wall, 3),
            "requested_rate": rate,
            "scan_to_cmd_ms": {
                "median": q(allv, 50),
                "p95": q(allv, 95),
                "max": q(allv, 100),
                "samples": int(allv.size),
                "per_robot_median": [q(x, 50) for x in lat],
            },
            "odom_lag_ms": (
                {
                    "median": q(lag * 1e3, 50),
                    "p99": q(lag * 1e3, 99),
                    "max": q(lag * 1e3, 100),
                    "late_ticks": int((lag > odom_period).sum()),
                    "ticks": int(lag.size),
                }
                if rate > 0
                else None
            ),
            "messages_published": dict(sorted(self.counts.items())),
            "lockstep_missed": self.missed,
            "lockstep_ticks_missed": self.ticks_missed,
            "events": self.events,
        }


def run_bridge(core: SimCore, opts: BridgeOptions, summary_path: str | None = None) -> dict[str, Any]:
    """Run the scenario to its end (or SIGINT/SIGTERM) and return the summary object.

    The summary has the SPEC §4 keys (one episode) plus ``ros``: the bridge's measurements.
    """
    import rclpy
    from geometry_msgs.msg import Twist, Vector3Stamped
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray, String
    from visualization_msgs.msg import MarkerArray

    from omniform.deploy.ros2 import msgs
    from omniform.deploy.ros2.markers import world_markers

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = rclpy.create_node("omniform_bridge")
    n = core.n
    ns = [f"/{opts.prefix}{i}" for i in range(n)]
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    # sensor streams keep a deep history: a reliable subscriber that falls behind for a moment (a bag
    # recorder on a loaded machine) then gets every message instead of losing the overwritten ones
    stream = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    pub_clock = node.create_publisher(Clock, "/clock", stream)
    pub_scan = [node.create_publisher(LaserScan, f"{s}/scan", stream) for s in ns]
    from nav_msgs.msg import Odometry

    pub_odom = [node.create_publisher(Odometry, f"{s}/odom", stream) for s in ns]
    pub_markers = node.create_publisher(MarkerArray, "/markers", reliable)
    pub_status = node.create_publisher(String, "/sim/status", latched)

    stats = BridgeStats(scan_latency=[[] for _ in range(n)], missed=[0] * n, ticks_missed=[0] * n)
    pub_tf, tf_frames = _tf_publishers(node, ns, stream, latched)
    if pub_tf is not None:
        stats.count("/tf_static")
    cond = threading.Condition()
    pending: set[int] = set()
    live: set[int] = set(range(n))
    sent_wall = [0.0] * n
    scan_stamp = [-1]  # ns of the scan being answered
    by_zeta: set[int] = set()  # agents whose scan answers are their zeta (see the module docstring)
    tick_pending: set[int] = set()
    tick_live: set[int] = set()  # agents that answer ticks with their motion broadcast
    tick_stamp = [0.0]
    seen_codes: set[tuple[int, str]] = set()

    def answered(i: int, now: float) -> None:
        if i in pending:
            stats.scan_latency[i].append(now - sent_wall[i])
            pending.discard(i)
        live.add(i)
        cond.notify_all()

    def on_cmd(i: int, m: Twist) -> None:
        now = time.perf_counter()
        with cond:
            core.set_command(i, m.linear.x, m.linear.y, m.angular.z)
            stats.count(f"{ns[i]}/cmd_vel")
            if i not in by_zeta:
                answered(i, now)

    def on_zeta(i: int, m: Vector3Stamped) -> None:
        now = time.perf_counter()
        with cond:
            by_zeta.add(i)
            if m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == scan_stamp[0]:
                answered(i, now)

    def on_motion(i: int, m: Float64MultiArray) -> None:
        with cond:
            # row 0 is the agent's own, stamped with the time of its tick
            if len(m.data) > 1 and m.data[1] >= tick_stamp[0] - 1e-6:
                tick_pending.discard(i)
                tick_live.add(i)
                cond.notify_all()

    def wait(waiting: set[int], timeout: float, alive: set[int], missed: list[int]) -> None:
        """Lockstep: wait (``cond`` held) until ``waiting`` is empty or ``timeout`` wall seconds;
        who did not answer is dropped from ``alive`` until it answers again."""
        deadline = time.perf_counter() + timeout
        while waiting and not stop.is_set():
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            cond.wait(left)
        for i in waiting:
            missed[i] += 1
            alive.discard(i)

    def on_status(i: int, m: String) -> None:
        try:
            d = json.loads(m.data)
        except ValueError:
            return
        for w in d.get("warnings", []):
            key = (i, str(w.get("code")))
            if key not in seen_codes:
                seen_codes.add(key)
                stats.events.append(
                    {"robot": i, "code": w.get("code"), "message": w.get("message"), "t": round(core.t, 3)}
                )

    for i, s in enumerate(ns):
        node.create_subscription(Twist, f"{s}/cmd_vel", lambda m, i=i: on_cmd(i, m), reliable)
        node.create_subscription(Vector3Stamped, f"{s}/zeta", lambda m, i=i: on_zeta(i, m), reliable)
        node.create_subscription(Float64MultiArray, f"{s}/motion", lambda m, i=i: on_motion(i, m), reliable)
        node.create_subscription(String, f"{s}/status", lambda m, i=i: on_status(i, m), reliable)
    spinner = Spinner(node)

    def publish_odom(t: float) -> None:
        pub_clock.publish(Clock(clock=msgs.stamp(t)))
        for i in range(n):
            c, s_ = math.cos(core.yaw[i]), math.sin(core.yaw[i])
            vx, vy = c * core.v[i, 0] + s_ * core.v[i, 1], -s_ * core.v[i, 0] + c * core.v[i, 1]
            pub_odom[i].publish(
                msgs.odom_message(
                    core.p[i, 0],
                    core.p[i, 1],
                    core.yaw[i],
                    vx,
                    vy,
                    core.omega[i],
                    t,
                    "world",
                    f"{ns[i][1:]}/base_link",
                )
            )
        stats.count("/clock")
        for s in ns:
            stats.count(f"{s}/odom")
        if pub_tf is not None:
            pub_tf.publish(msgs.tf_message(core.p, core.yaw, t, tf_frames))
            stats.count("/tf")

    def status(final: dict[str, Any] | None = None) -> None:
        d: dict[str, Any] = {"t": round(core.t, 3), "status": core.score.status}
        if final is not None:
            d["summary"] = final
        pub_status.publish(String(data=json.dumps(d)))
        stats.count("/sim/status")

    try:
        _wait_for_agents(node, ns, opts.wait_agents, stop, opts.subscribers)
        odom_every = max(1, round(1.0 / (core.settings.odom_rate * core.dt)))
        scan_period = core.settings.lidar.period
        next_scan = 0.0
        next_marker = 0.0
        next_status = 0.0
        last_scans: np.ndarray | None = None
        stats.wall_start = time.perf_counter()
        while not core.done and not stop.is_set():
            t = core.t
            if core.step_count % odom_every == 0:
                with cond:
                    tick_stamp[0] = t
                    tick_pending.clear()
                    tick_pending.update(tick_live)
                publish_odom(t)
                if opts.rate > 0:
                    stats.lag.append(time.perf_counter() - (stats.wall_start + t / opts.rate))
                else:
                    with cond:
                        wait(tick_pending, opts.tick_timeout, tick_live, stats.ticks_missed)
            if t >= next_scan - 1e-9:
                next_scan += scan_period
                ranges = core.scan()
                last_scans = ranges
                with cond:
                    pending.clear()
                    pending.update(live)
                    now = time.perf_counter()
                    st = msgs.stamp(t)
                    scan_stamp[0] = st.sec * 1_000_000_000 + st.nanosec
                    for i in range(n):
                        sent_wall[i] = now
                        pub_scan[i].publish(
                            msgs.scan_message(ranges[i], core.settings.lidar, t, f"{ns[i][1:]}/laser")
                        )
                        stats.count(f"{ns[i]}/scan")
                    if opts.rate == 0:
                        wait(pending, opts.lockstep_timeout, live, stats.missed)
            if t >= next_marker - 1e-9:
                next_marker += opts.marker_period
                pub_markers.publish(world_markers(core, last_scans, lifetime=2 * opts.marker_period))
                stats.count("/markers")
            if t >= next_status - 1e-9:
                next_status += opts.status_period
                status()
            with cond:
                core.step()
            if opts.rate > 0:
                ahead = stats.wall_start + core.t / opts.rate - time.perf_counter()
                if ahead > 0:
                    stop.wait(ahead)
        if not core.done:
            core.stop("interrupted" if stop.is_set() else "timeout")
        stats.wall_end = time.perf_counter()
        stats.sim_end = core.t
        publish_odom(core.t)
        summary = _summary(core, stats, opts)
        status(summary)
        # every reliable message acknowledged by its subscribers before the node dies
        for pub in (*pub_scan, *pub_odom, pub_clock, pub_markers, *([pub_tf] if pub_tf else [])):
            pub.wait_for_all_acked(Duration(seconds=1.0))
        time.sleep(0.2)  # the latched summary goes out too
        if summary_path:
            with open(summary_path, "w") as f:
                json.dump(summary, f)
        return summary
    finally:
        spinner.close()
        node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _tf_publishers(node: Any, ns: list[str], qos: Any, latched: Any) -> tuple[Any, list[tuple[str, str]]]:
    """The ``/tf`` publisher and its (parent, child) frame pairs; publishes ``/tf_static`` once.

    Returns (None, []) when ``tf2_msgs`` is not installed (the bridge then publishes no TF)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        log.warning(
            "no /tf: tf2_msgs is not installed "
            "(make tf2-msgs, or python -m omniform.deploy.ros2.tf2_msgs_build)"
        )
        return None, []
    from omniform.deploy.ros2 import msgs

    robots = [s[1:] for s in ns]
    static = [("world", f"{r}/odom") for r in robots] + [(f"{r}/base_link", f"{r}/laser") for r in robots]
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


def _summary(core: SimCore, stats: BridgeStats, opts: BridgeOptions) -> dict[str, Any]:
    res = core.result()
    return {
        "scenario": core.scenario.name,
        "controller": core.scenario.controller.type,
        "backend": "ros2",
        "episodes": 1,
        "success_rate": 1.0 if res["success"] else 0.0,
        "wall_time_s": round(stats.wall_end - stats.wall_start, 3),
        "results": [res],
        "ros": {
            **stats.summary(opts.rate, 1.0 / core.settings.odom_rate),
            "final_speed": [round(float(v), 4) for v in np.hypot(core.v[:, 0], core.v[:, 1])],
            "final_position": [[round(float(x), 4) for x in p] for p in core.p],
        },
    }
