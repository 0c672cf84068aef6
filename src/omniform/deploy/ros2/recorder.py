"""Record ROS 2 topics to a rosbag2 bag in MCAP storage with ``rosbags`` (no ros2 CLI needed).

A :class:`BagRecorder` is a node that subscribes to every topic it discovers (re-checking the graph
twice a second) with raw subscriptions, so messages are written as the CDR bytes that arrived, with
the reception time as the bag timestamp. Message definitions and type hashes come from the rosbags
type store of the wheels' ROS distribution (Kilted), so the bag opens in ``ros2 bag``, Foxglove and
``rosbags.highlevel.AnyReader``.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["BagRecorder", "bag_counts"]

# topics that are transient-local by convention (tf2's static broadcaster); a transient-local
# subscription would not match a volatile publisher, so only these get one
LATCHED = frozenset({"/tf_static"})


class BagRecorder:
    """Records all topics of the current domain into the bag directory ``path`` (must not exist).

    Args:
        path: bag directory to create.
        topics: topics to subscribe to at once (more are added as they are discovered).
        node: the rclpy node to create subscriptions on (the caller spins it).
    """

    def __init__(self, path: str | Path, node: Any, topics: dict[str, str] | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise ValueError(f"bag {self.path} exists already; choose a new path")
        self.node = node
        self.typestore = get_typestore(Stores.ROS2_KILTED)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.lock = threading.Lock()
        self.connections: dict[str, Any] = {}
        self.subs: list[Any] = []
        self.counts: dict[str, int] = {}
        self.closed = False
        self.last_write = time.monotonic()
        for name, kind in (topics or {}).items():
            self._subscribe(name, kind)
        self.timer = node.create_timer(0.5, self.discover)

    def _subscribe(self, topic: str, ros_type: str) -> None:
        import importlib

        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        if topic in self.connections:
            return
        pkg, _, name = ros_type.split("/")
        try:
            cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        except (ImportError, AttributeError):
            return  # a type this environment cannot deserialize is skipped, not fatal
        with self.lock:
            self.connections[topic] = self.writer.add_connection(topic, ros_type, typestore=self.typestore)
            self.counts[topic] = 0
        # keep-all: a reader that keeps only the last N would drop the oldest while the executor lags
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        if topic in LATCHED:  # published once: a late subscription still gets it
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        self.subs.append(
            self.node.create_subscription(
                cls, topic, lambda data, t=topic: self._write(t, data), qos, raw=True
            )
        )

    def discover(self) -> None:
        """Subscribe to topics that appeared since the last check."""
        for topic, types in self.node.get_topic_names_and_types():
            if (
                topic not in self.connections
                and types
                and not topic.startswith("/rosout")
                and topic != "/parameter_events"
            ):
                self._subscribe(topic, types[0])

    def _write(self, topic: str, data: bytes) -> None:
        stamp = self.node.get_clock().now().nanoseconds
        with self.lock:
            if self.closed:
                return
            self.writer.write(self.connections[topic], stamp, data)
            self.counts[topic] += 1
            self.last_write = time.monotonic()

    def settle(self, quiet: float = 0.5, timeout: float = 10.0) -> None:
        """Wait until no message has arrived for ``quiet`` s (at most ``timeout`` s): messages the
        middleware has delivered but the executor has not handed over yet still get written."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                idle = time.monotonic() - self.last_write
            if idle >= quiet:
                return
            time.sleep(min(quiet - idle, 0.1) + 0.01)

    def close(self) -> dict[str, int]:
        """Finish the bag (writes metadata.yaml); returns messages per topic."""
        with self.lock:
            if not self.closed:
                self.closed = True
                self.timer.cancel()
                self.writer.close()
        return dict(self.counts)


def bag_counts(path: str | Path) -> dict[str, tuple[str, int]]:
    """Messages per topic in a rosbag2 directory: ``{topic: (message type, count)}``."""
    from rosbags.rosbag2 import Reader

    with Reader(Path(path)) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
