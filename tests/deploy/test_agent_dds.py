"""One agent process over DDS fed by best-effort "drivers": it connects, survives bad input (an
unreadable first scan, a wrong-length scan, NaN odometry) with a named status, never commands past
the actuator's limits, and moves again on good input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

# the drivers: best-effort scan and odometry publishers (the sensor-data profile), as a lidar or base
# driver publishes them; a RELIABLE subscription on the agent's side would not match them
_DRIVERS = r"""
import json, math, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

rclpy.init()
n = rclpy.create_node("fake_drivers")
scan_pub = n.create_publisher(LaserScan, "/robot0/scan", qos_profile_sensor_data)
best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
odom_pub = n.create_publisher(Odometry, "/robot0/odom", best_effort)
zeta_pub = {j: n.create_publisher(Vector3Stamped, f"/robot{j}/zeta", 10) for j in (1, 2)}
cmds, status = [], []
def on_cmd(m):
    cmds.append((m.linear.x, m.linear.y, m.angular.z))
def on_status(m):
    status.append((phase[0], json.loads(m.data)))
n.create_subscription(Twist, "/robot0/cmd_vel", on_cmd, 10)
n.create_subscription(String, "/robot0/status", on_status, 10)
phase = ["connect"]
t_end = time.monotonic() + 60
def matched():
    return [scan_pub.get_subscription_count(), odom_pub.get_subscription_count()]
while min(matched()) < 1 and time.monotonic() < t_end:
    rclpy.spin_once(n, timeout_sec=0.05)
connected = matched()

def scan(beams, inc):
    m = LaserScan()
    m.header.stamp = n.get_clock().now().to_msg()
    m.header.frame_id = "robot0/laser"
    m.angle_min, m.angle_increment = -math.pi, inc
    m.angle_max = -math.pi + inc * beams
    m.scan_time, m.range_min, m.range_max = 1 / 5.5, 0.15, 5.5
    m.ranges = [2.0] * beams  # a round wall 2 m away
    return m

def odom(x):
    m = Odometry()
    m.header.stamp = n.get_clock().now().to_msg()
    m.header.frame_id = "world"
    m.pose.pose.position.x, m.pose.pose.position.y = x, -0.5
    m.pose.pose.orientation.w = 1.0
    return m

# (phase, seconds, scan beams, angle increment, odometry x)
plan = [("bad_geometry", 1.5, 360, 0.0, 0.5), ("good", 2.0, 360, 2 * math.pi / 360, 0.5),
        ("wrong_length", 1.5, 180, 2 * math.pi / 360, 0.5),
        ("nan_odom", 1.5, 360, 2 * math.pi / 360, math.nan),
        ("recovered", 2.0, 360, 2 * math.pi / 360, 0.5)]
for name, secs, beams, inc, x in plan:
    phase[0] = name
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < secs:
        odom_pub.publish(odom(x))
        for j, p in zeta_pub.items():
            z = Vector3Stamped()
            z.header.stamp = n.get_clock().now().to_msg()
            p.publish(z)
        if k % 9 == 0:
            scan_pub.publish(scan(beams, inc))
        k += 1
        end = time.monotonic() + 0.02
        while time.monotonic() < end:
            rclpy.spin_once(n, timeout_sec=0.005)

# the read-only parameters the agent reports (wall-gap carries no payload: -1), and a refused set
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
def call(srv, name, req):
    c = n.create_client(srv, "/robot0/omniform_agent/" + name)
    c.wait_for_service(timeout_sec=10)
    f = c.call_async(req)
    rclpy.spin_until_future_complete(n, f, timeout_sec=10)
    return f.result()
names = ["payload_formation_bound", "payload_max_accel"]
got = call(GetParameters, "get_parameters", GetParameters.Request(names=names))
value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.0)
one = Parameter(name="payload_formation_bound", value=value)
put = call(SetParameters, "set_parameters", SetParameters.Request(parameters=[one]))
reported = [v.double_value for v in got.values] if got else None
refused = (not put.results[0].successful) if put else None
out = {"matched": connected, "cmds": cmds, "status": status, "reported": reported, "refused": refused}
print(json.dumps(out))
"""


def test_agent_connects_to_best_effort_drivers_and_survives_bad_input() -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(20 + (os.getpid() * 3 + 97) % 80))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    agent = subprocess.Popen(
        [sys.executable, "-m", "omniform.cli.main", "ros", "agent", "--robot", "0", "--scenario", "wall-gap",
         "--param", "status_rate:=10.0"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        drivers = [sys.executable, "-c", _DRIVERS]
        out = subprocess.run(drivers, env=env, capture_output=True, text=True, timeout=150)
        assert out.returncode == 0, out.stderr[-3000:]
        alive = agent.poll() is None
    finally:
        agent.send_signal(2)
        _, err = agent.communicate(timeout=30)
    assert alive, err[-3000:]
    assert agent.returncode == 0 and "Traceback" not in err, err[-3000:]
    d: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["matched"] == [1, 1]  # both best-effort publishers matched the agent's subscriptions
    by_phase: dict[str, list[dict[str, Any]]] = {}
    for phase, s in d["status"]:
        by_phase.setdefault(phase, []).append(s)

    def messages(phase: str) -> dict[str, str]:
        return {w["code"]: w["message"] for s in by_phase[phase][3:] for w in s["warnings"]}

    assert "angle_increment 0" in messages("bad_geometry")["scan_invalid"]
    assert {s["state"] for s in by_phase["bad_geometry"][3:]} == {"waiting"}
    assert by_phase["good"][-1]["state"] == "moving"
    w = messages("wrong_length")
    assert "180 ranges" in w["scan_invalid"] and "scan_stale" not in w
    assert "x is NaN" in messages("nan_odom")["odom_invalid"]
    assert by_phase["recovered"][-1]["state"] == "moving", by_phase["recovered"][-1]
    speeds = [(vx * vx + vy * vy) ** 0.5 for vx, vy, _ in d["cmds"]]
    assert max(speeds) <= 0.7 + 1e-9 and max(speeds) > 0.1
    assert all(wz == 0.0 for _, _, wz in d["cmds"])
    # the payload's bounds are read-only parameters of the node (-1: no payload in wall-gap)
    assert d["reported"] == [-1.0, -1.0] and d["refused"] is True
    assert all(s["payload"] is None for s in by_phase["good"])
