"""tf2_msgs built into the environment by ``tf2_msgs_build`` (``make`` runs it): the message imports,
its wire type is ROS 2 Kilted's tf2_msgs/msg/TFMessage (same type hash, CDR an independent decoder
reads), and the bridge's TF messages hold the poses they are given."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from omniform.deploy.ros2 import msgs, tf2_msgs_build
from omniform.deploy.ros2.env import dds_environment

KILTED = get_typestore(Stores.ROS2_KILTED)
TYPE = "tf2_msgs/msg/TFMessage"


def test_the_installed_build_is_current() -> None:
    # make built it with this script from the installed generators (else: make tf2-msgs)
    assert tf2_msgs_build.is_current()


def test_tf_message_is_kilted_tfmessage_on_the_wire() -> None:
    p = np.array([[1.25, -0.5], [3.0, 2.0]])
    yaw = np.array([0.3, -2.5])
    frames = [(f"robot{i}/odom", f"robot{i}/base_link") for i in range(2)]
    m = msgs.tf_message(p, yaw, 12.345, frames)
    from rclpy.serialization import serialize_message

    decoded = KILTED.deserialize_cdr(serialize_message(m), TYPE)  # rosbags' own CDR decoder
    assert len(decoded.transforms) == 2
    for i, tr in enumerate(decoded.transforms):
        assert tr.header.frame_id == f"robot{i}/odom" and tr.child_frame_id == f"robot{i}/base_link"
        assert tr.header.stamp.sec == 12 and tr.header.stamp.nanosec == 345_000_000
        v = tr.transform.translation
        assert (v.x, v.y, v.z) == (p[i, 0], p[i, 1], 0.0)
        q = tr.transform.rotation
        assert msgs.quat_to_yaw(q.x, q.y, q.z, q.w) == pytest.approx(yaw[i], abs=1e-12)
        assert math.hypot(q.z, q.w) == pytest.approx(1.0)
    # an identity, and a lidar mounted 5 cm ahead, turned by 0.3 rad
    static = msgs.static_tf_message(
        [("world", "robot0/odom", (0.0, 0.0, 0.0)), ("robot0/base_link", "robot0/laser", (0.05, 0.0, 0.3))],
        0.0,
    )
    back = KILTED.deserialize_cdr(serialize_message(static), TYPE)
    assert back.transforms[0].transform.rotation.w == 1.0
    mount = back.transforms[1].transform
    assert (mount.translation.x, mount.translation.y) == (0.05, 0.0)
    r = mount.rotation
    assert msgs.quat_to_yaw(r.x, r.y, r.z, r.w) == pytest.approx(0.3, abs=1e-12)


def test_publisher_advertises_the_kilted_type_hash() -> None:
    # what a standard subscriber (RViz, a tf2 listener) matches against in discovery
    code = (
        "import rclpy\n"
        "from tf2_msgs.msg import TFMessage\n"
        "rclpy.init()\n"
        "node = rclpy.create_node('tf_hash_probe')\n"
        "node.create_publisher(TFMessage, '/tf', 10)\n"
        "info = node.get_publishers_info_by_topic('/tf')[0]\n"
        "print(info.topic_type, info.topic_type_hash)\n"
        "node.destroy_node()\n"
        "rclpy.shutdown()\n"
    )
    env = dds_environment(domain_id=20 + (os.getpid() * 3 + 7) % 80)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    kind, type_hash = out.stdout.split()
    assert kind == TYPE
    assert type_hash == KILTED.hash_rihs01(TYPE)
