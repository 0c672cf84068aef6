"""``omniform ros agent``: one robot's controller as a ROS 2 node (namespace ``/<prefix><i>``).

Subscribes ``scan`` (sensor_msgs/LaserScan), ``odom`` (nav_msgs/Odometry), ``goal``
(geometry_msgs/PoseStamped, frame ``world``: replaces the scenario's goal) and every graph
neighbour j's ``/<prefix><j>/zeta`` (geometry_msgs/Vector3Stamped: x, y = ζ_j, z = its halt
level; with the consensus centroid also ``/<prefix><j>/centroid``, geometry_msgs/PointStamped) and
``/<prefix><j>/motion`` (std_msgs/Float64MultiArray, rows ``robot, t, x, y, yaw, vx, vy``: j's
odometry pose and world velocity, and the newest rows j heard of the other robots).
Publishes ``cmd_vel`` (geometry_msgs/Twist, body frame), ``zeta``, ``motion``, ``centroid``
(consensus), ``dwa_velocity`` (``controller.type: dwa``: geometry_msgs/Vector3Stamped, its DWA
velocity for the neighbours' agreement term, which it subscribes from its graph neighbours) and
``status`` (std_msgs/String, JSON: state, warnings, latency).

The command is computed in the scan callback (:class:`omniform.deploy.ros2.core.AgentCore`) and
published at once, and between scans by a timer at ``control_rate`` from the last scan moved by the
odometry (own and relayed); that timer also publishes ``zeta`` and ``motion``. A watchdog timer
publishes a zero command while the scan or odometry is stale or a neighbour is lost, and on
shutdown the node sends a last zero command. ROS parameters (``--ros-args
-p name:=value``) override the settings: ``centroid``, ``scan_timeout``, ``odom_timeout``,
``neighbour_timeout``, ``prior``, ``odom_origin`` ([x, y, yaw]), ``shroud_radius``,
``lidar_mount`` ([x, y, yaw]), ``sample_gain``, ``perception`` (``fast`` or ``reference``),
``control_rate`` (Hz, 0: a command per scan only), ``broadcast_motion`` (``""``: the scenario's
``sensing.perception.broadcast_motion``, or ``true`` / ``false``), ``motion_timeout`` (s),
``link_latency`` (s, the delay the formation gain bound allows for),
``watchdog_rate`` (Hz), ``status_rate`` (Hz).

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
import math
import signal
import threading
import time
from collections import deque
from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.deploy.ros2.core import MOTION_FIELDS, AgentCore, AgentSettings
from omniform.perception.lidar import LidarConfig

log = logging.getLogger("omniform.ros.agent")

__all__ = ["run_agent"]

_PARAMS: dict[str, Any] = {
    "centroid": "",
    "scan_timeout": 0.6,
    "odom_timeout": 0.25,
    "neighbour_timeout": 1.0,
    "prior": "start",
    "odom_origin": [0.0, 0.0, 0.0],
    "shroud_radius": 0.1,
    "lidar_mount": [0.0, 0.0, 0.0],
    "sample_gain": -1.0,  # < 0: the scenario's controller.fixes.sampled_gain
    "perception": "fast",
    "control_rate": 50.0,
    "broadcast_motion": "",
    "motion_timeout": 0.5,
    "link_latency": 0.02,
    "watchdog_rate": 10.0,
    "status_rate": 2.0,
}


def lidar_from_scan(m: Any, shroud_radius: float, mount: tuple[float, float, float]) -> LidarConfig:
    """The :class:`LidarConfig` a ``LaserScan`` describes (beams, angles, limits, rate)."""
    beams = len(m.ranges)
    if beams < 1 or m.angle_increment <= 0:
        raise ValueError(f"unusable LaserScan: {beams} ranges, angle_increment {m.angle_increment}")
    fov = abs(m.angle_increment) * beams
    if abs(fov - 2 * math.pi) < 1e-4 or fov > 2 * math.pi:
        fov = 2 * math.pi  # a full circle whose float32 increment does not add up to 2π exactly
    rate = 1.0 / m.scan_time if m.scan_time > 0 else 5.5
    return LidarConfig(
        beams=beams,
        fov=fov,
        min_range=max(float(m.range_min), 0.0),
        max_range=float(m.range_max),
        rate_hz=rate,
        noise_sd_rel=0.0,
        dropout=0.0,
        shroud_radius=shroud_radius,
        mount_offset=(mount[0], mount[1]),
        mount_yaw=mount[2],
        angle_min=float(m.angle_min),
    )


def run_agent(
    scenario: Scenario,
    robot: int,
    prefix: str = "robot",
    sim_time: bool = False,
    ros_args: list[str] | None = None,
    stats_path: str | None = None,
) -> dict[str, Any]:
    """Run robot ``robot``'s node until SIGINT/SIGTERM; returns its final statistics."""
    import rclpy
    from geometry_msgs.msg import PointStamped, PoseStamped, Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

    from omniform.deploy.ros2 import msgs

    if not 0 <= robot < scenario.n_robots:
        raise ValueError(
            f"--robot {robot} does not exist: the scenario has robots 0..{scenario.n_robots - 1}"
        )
    rclpy.init(args=["omniform", *(ros_args or [])], signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    ns = f"/{prefix}{robot}"
    node = rclpy.create_node(
        "omniform_agent",
        namespace=ns,
        parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)] if sim_time else [],
    )
    for k, v in _PARAMS.items():
        node.declare_parameter(k, v)

    def par(k: str) -> Any:
        return node.get_parameter(k).value

    bm = str(par("broadcast_motion")).strip().lower()
    if bm not in ("", "true", "false"):
        raise ValueError(f"parameter broadcast_motion must be '', 'true' or 'false', got {bm!r}")
    settings = AgentSettings(
        robot=robot,
        centroid=par("centroid") or None,
        scan_timeout=float(par("scan_timeout")),
        odom_timeout=float(par("odom_timeout")),
        neighbour_timeout=float(par("neighbour_timeout")),
        prior=str(par("prior")),
        odom_origin=tuple(float(x) for x in par("odom_origin")),  # type: ignore[arg-type]
        sample_gain=None if float(par("sample_gain")) < 0 else float(par("sample_gain")),
        perception=str(par("perception")),
        control_rate=float(par("control_rate")),
        broadcast_motion=None if bm == "" else bm == "true",
        motion_timeout=float(par("motion_timeout")),
        link_latency=float(par("link_latency")),
    )
    core = AgentCore(scenario, settings)
    w0 = time.perf_counter()
    core.warm_up()  # before the subscriptions exist, so the bridge waits for a ready agent
    warm_up_s = time.perf_counter() - w0
    shroud = float(par("shroud_radius"))
    mount = tuple(float(x) for x in par("lidar_mount"))
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    # odometry: only the newest pose counts. The executor takes one message per subscription per
    # wait, so a backlog (a burst from a lockstep simulator, or a node that was busy) would make a
    # scan wait for the backlog to be taken one by one before its own odometry is reached
    qos_odom = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    pub_cmd = node.create_publisher(Twist, "cmd_vel", qos)
    pub_zeta = node.create_publisher(Vector3Stamped, "zeta", qos)
    pub_status = node.create_publisher(String, "status", qos)
    # the motion broadcast: only the newest rows matter, a lagging subscriber loses nothing by skipping
    pub_motion = node.create_publisher(Float64MultiArray, "motion", qos_odom)
    pub_centroid = (
        node.create_publisher(PointStamped, "centroid", qos) if core.centroid == "consensus" else None
    )
    # controller.type dwa: the DWA velocity for the neighbours' agreement term
    pub_dwa = node.create_publisher(Vector3Stamped, "dwa_velocity", qos) if core.is_dwa else None
    lock = threading.Lock()
    latency: deque[float] = deque(maxlen=2000)
    cpu: deque[float] = deque(maxlen=2000)
    compute: deque[float] = deque(maxlen=2000)  # the latency less the wait for odometry
    first_latency: list[float] = []
    counts = {
        "scans": 0,
        "commands": 0,
        "tick_commands": 0,
        "zero_commands": 0,
        "zeta_sent": 0,
        "motion_sent": 0,
        "waited_for_odom": 0,
    }
    last_warn: list[str] = []
    lidar_set = False

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def publish_status(t: float) -> None:
        d = core.status(t)
        lat = np.asarray(latency) * 1e3
        d["latency_ms"] = _summary(lat, 3)
        d["compute_ms"] = _summary(np.asarray(compute) * 1e3, 3)
        d["cpu_ms"] = _summary(np.asarray(cpu) * 1e3, 3)
        d["perception"] = settings.perception
        d["counts"] = dict(counts)
        d["centroid_source"] = core.centroid
        pub_status.publish(String(data=json.dumps(d)))
        codes = [w["code"] for w in d["warnings"]]
        for w in d["warnings"]:
            if w["code"] not in last_warn:
                node.get_logger().warning(w["message"])
        last_warn[:] = codes

    # a scan waits (briefly) for the odometry of its own time: scans and odometry come on separate
    # topics and the executor may serve a scan before the odometry messages queued ahead of it
    # (ranges, stamp, arrival perf_counter, CPU and wall s spent on it in its own callback)
    pending: list[tuple[np.ndarray, float, float, float, float]] = []
    # the odometry period: the smallest of the recent stamp gaps, since the depth-1 odometry queue
    # skips samples whenever the node was busy (a gap of several periods)
    odom_gaps: deque[float] = deque([0.02], maxlen=25)
    max_wait = 0.1  # wall seconds a scan may wait for its odometry

    def process() -> None:
        c0, w0 = time.process_time(), time.perf_counter()
        ranges, t, t0, c_spent, w_spent = pending.pop()
        u = core.on_scan(ranges, t)
        pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
        w1 = time.perf_counter()
        latency.append(w1 - t0)
        compute.append(w1 - w0 + w_spent)
        cpu.append(time.process_time() - c0 + c_spent)
        if not first_latency:
            first_latency.append(latency[-1])
        counts["scans"] += 1
        counts["commands"] += 1
        level = publish_zeta(t)
        if level == 1:
            node.get_logger().warning(f"stopped at t = {t:.2f} s: {core.fault(t)}")
        if pub_centroid is not None:
            est = core.centroid_estimate()
            if est is not None:
                pc = PointStamped()
                pc.header.stamp = msgs.stamp(t)
                pc.header.frame_id = "world"
                pc.point = msgs.point(*est)
                pub_centroid.publish(pc)
        core.advance()  # the controller state over the scan period, after the command is out

    def publish_zeta(t: float) -> int:
        z = msgs.vector_stamped(float(core.zeta[0]), float(core.zeta[1]), t, "world")
        level = core.halt_level(t)
        z.vector.z = float(level)  # 0 moving, else hops to the robot that stopped first
        pub_zeta.publish(z)
        counts["zeta_sent"] += 1
        v = core.v_dwa
        if pub_dwa is not None and v is not None:
            pub_dwa.publish(msgs.vector_stamped(float(v[0]), float(v[1]), t, "world"))
        return level

    motion_dims = [
        MultiArrayDimension(label="robot", size=0, stride=0),
        MultiArrayDimension(label="field", size=len(MOTION_FIELDS), stride=len(MOTION_FIELDS)),
    ]

    def publish_motion(t: float) -> None:
        rows = core.motion_rows(t)
        if not rows.shape[0]:
            return
        m = Float64MultiArray()
        motion_dims[0].size = rows.shape[0]
        motion_dims[0].stride = rows.size
        m.layout.dim = motion_dims
        m.data = rows.ravel().tolist()
        pub_motion.publish(m)
        counts["motion_sent"] += 1

    def tick() -> None:
        t = now()
        with lock:
            if not pending:  # a scan waiting for its odometry is answered by on_odom
                u = core.on_tick(t)
                if u is not None:
                    pub_cmd.publish(msgs.twist(float(u[0]), float(u[1])))
                    counts["tick_commands"] += 1
                    publish_zeta(t)
            publish_motion(t)

    def odom_caught_up() -> bool:
        return bool(pending) and core.odom_t >= pending[-1][1] - 1.01 * min(odom_gaps)

    def on_scan(m: LaserScan) -> None:
        nonlocal lidar_set
        t0 = time.perf_counter()
        c0 = time.process_time()
        with lock:
            if not lidar_set:
                core.set_lidar(lidar_from_scan(m, shroud, mount))  # type: ignore[arg-type]
                lidar_set = True
            ranges = np.asarray(m.ranges, dtype=np.float64)
            if ranges.shape[0] != core.lidar.beams:
                node.get_logger().error(
                    f"scan has {ranges.shape[0]} beams, expected {core.lidar.beams}; ignored"
                )
                return
            if pending:
                process()  # an older scan still waiting is answered first, never dropped
            pending.append(
                (ranges, msgs.seconds(m.header.stamp), t0, time.process_time() - c0, time.perf_counter() - t0)
            )
            if odom_caught_up():
                process()
            else:
                counts["waited_for_odom"] += 1

    def on_odom(m: Odometry) -> None:
        p = m.pose.pose
        o = p.orientation
        with lock:
            v = m.twist.twist
            stamp = msgs.seconds(m.header.stamp)
            if 0.0 < stamp - core.odom_t < 1.0:
                odom_gaps.append(stamp - core.odom_t)
            core.on_odom(
                p.position.x,
                p.position.y,
                msgs.quat_to_yaw(o.x, o.y, o.z, o.w),
                stamp,
                v.linear.x,
                v.linear.y,
                v.angular.z,
            )
            if odom_caught_up():
                process()

    def on_goal(m: PoseStamped) -> None:
        if m.header.frame_id not in ("", "world"):
            node.get_logger().error(f"goal in frame {m.header.frame_id!r} ignored: give it in 'world'")
            return
        with lock:
            core.set_goal([(m.pose.position.x, m.pose.position.y)])
        node.get_logger().info(f"new goal ({m.pose.position.x:.2f}, {m.pose.position.y:.2f})")

    def on_zeta(j: int, m: Vector3Stamped) -> None:
        with lock:
            # the later of arrival and send time: under a busy sim clock the arrival time can lag
            # the scans it is compared with, and across robots the sender's clock can lag ours
            t = max(now(), msgs.seconds(m.header.stamp))
            core.on_neighbour_zeta(j, m.vector.x, m.vector.y, t, m.vector.z)

    def on_motion(j: int, m: Float64MultiArray) -> None:
        data = np.asarray(m.data, dtype=np.float64)
        if data.size % len(MOTION_FIELDS):
            node.get_logger().error(
                f"motion message from robot {j} has {data.size} values, not rows of {len(MOTION_FIELDS)}; "
                "ignored"
            )
            return
        with lock:
            core.on_motion(data.reshape(-1, len(MOTION_FIELDS)))

    def on_dwa(j: int, m: Vector3Stamped) -> None:
        with lock:
            core.on_neighbour_dwa(j, m.vector.x, m.vector.y)

    def on_centroid(j: int, m: PointStamped) -> None:
        with lock:
            core.on_neighbour_centroid(j, m.point.x, m.point.y)

    def watchdog() -> None:
        t = now()
        with lock:
            if pending and time.perf_counter() - pending[-1][2] > max_wait:
                process()  # its odometry did not come: answer with what there is (may be a stop)
            safe, _ = core.check(t)
            if not safe:
                pub_cmd.publish(msgs.twist(0.0, 0.0))
                counts["zero_commands"] += 1

    def status_tick() -> None:
        with lock:
            publish_status(now())

    # odometry first: the executor serves ready subscriptions in creation order, so an odometry
    # message queued with a scan is taken first and the scan need not wait for it
    node.create_subscription(Odometry, "odom", on_odom, qos_odom)
    node.create_subscription(LaserScan, "scan", on_scan, qos)
    node.create_subscription(PoseStamped, "goal", on_goal, qos)
    for j in core.neighbours:
        node.create_subscription(Vector3Stamped, f"/{prefix}{j}/zeta", lambda m, j=j: on_zeta(j, m), qos)
        node.create_subscription(
            Float64MultiArray, f"/{prefix}{j}/motion", lambda m, j=j: on_motion(j, m), qos_odom
        )
        if core.is_dwa:
            node.create_subscription(
                Vector3Stamped, f"/{prefix}{j}/dwa_velocity", lambda m, j=j: on_dwa(j, m), qos
            )
        if core.centroid == "consensus":
            node.create_subscription(
                PointStamped, f"/{prefix}{j}/centroid", lambda m, j=j: on_centroid(j, m), qos
            )
    # the tick: between-scan commands at control_rate, and the motion broadcast (50 Hz if ticks are off)
    node.create_timer(1.0 / (settings.control_rate or 50.0), tick)
    node.create_timer(1.0 / float(par("watchdog_rate")), watchdog)
    node.create_timer(1.0 / float(par("status_rate")), status_tick)
    node.get_logger().info(
        f"robot {robot}: {scenario.controller.type}, neighbours {core.neighbours}, centroid {core.centroid}, "
        f"sim time {sim_time}, "
        f"perception {settings.perception}, control {settings.control_rate:g} Hz, motion broadcast "
        f"{core.broadcast}, c_f {core.agent.c_f:.3g} (ready in {warm_up_s:.1f} s)"
    )
    try:
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
        with lock:
            pub_cmd.publish(msgs.twist(0.0, 0.0))  # never leave a moving command behind
            counts["zero_commands"] += 1
            publish_status(now())
        time.sleep(0.05)
        stats = {
            "robot": robot,
            "perception": settings.perception,
            "warm_up_s": round(warm_up_s, 3),
            "latency_ms": _summary(np.asarray(latency) * 1e3),
            "compute_ms": _summary(np.asarray(compute) * 1e3),
            "cpu_ms": _summary(np.asarray(cpu) * 1e3),
            "first_scan_ms": first_latency[0] * 1e3 if first_latency else None,
            "counts": counts,
            "warnings_at_exit": last_warn,
        }
        if stats_path:
            with open(stats_path, "w") as f:
                json.dump(stats, f)
        return stats
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _summary(ms: np.ndarray, digits: int | None = None) -> dict[str, Any] | None:
    """Median, p95, max and count of per-scan figures in ms (None without samples)."""
    if not ms.size:
        return None
    d = {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}
    if digits is not None:
        d = {k: round(v, digits) for k, v in d.items()}
    return {**d, "samples": int(ms.size)}
