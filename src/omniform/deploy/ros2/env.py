"""The DDS environment of omniform's ROS 2 processes, and a clear error when the extra is missing.

Nothing here imports rclpy, so the CLI can report a missing ``omniform[ros2]`` install as an error
message instead of a traceback.

Environment variables (ROS 2 Kilted, the distribution of the PyPI wheels pinned in ``omniform[ros2]``):

* ``ROS_DOMAIN_ID``: DDS domain (0–101 is safe on Linux); nodes only see nodes of the same domain,
  so parallel runs on one machine use different domains.
* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: discovery stays on this machine (the successor of the
  deprecated ``ROS_LOCALHOST_ONLY=1``). ``omniform ros launch`` sets it unless ``--network``.
* ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``: the middleware; Fast DDS is the one the extra installs.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator, Mapping

__all__ = ["RMW", "RosUnavailableError", "dds_environment", "require_ros", "ros_session"]

RMW = "rmw_fastrtps_cpp"
MAX_DOMAIN_ID = 101


class RosUnavailableError(RuntimeError):
    """rclpy or a message package cannot be imported."""


def require_ros() -> None:
    """Import rclpy and the message packages, or raise :class:`RosUnavailableError` saying what to install."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import rosgraph_msgs.msg  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as exc:
        raise RosUnavailableError(
            f"ROS 2 is not available ({exc}); install the extra: pip install 'omniform[ros2]'"
        ) from exc


def dds_environment(
    domain_id: int | None = None, localhost: bool = True, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """The environment for a child ROS 2 process.

    Args:
        domain_id: ``ROS_DOMAIN_ID`` to set (kept from ``base`` when None).
        localhost: keep discovery on this machine.
        base: the environment to start from (default ``os.environ``).

    Raises:
        ValueError: the domain id is outside 0..101.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault("RMW_IMPLEMENTATION", RMW)
    if localhost:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated; setting both only adds a warning
    if domain_id is not None:
        if not 0 <= int(domain_id) <= MAX_DOMAIN_ID:
            raise ValueError(f"ROS domain id must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    return env


def apply_environment(domain_id: int | None = None, localhost: bool = True) -> None:
    """:func:`dds_environment` applied to this process (before ``rclpy.init``)."""
    os.environ.update(dds_environment(domain_id, localhost))


@contextlib.contextmanager
def ros_session(args: list[str] | None = None) -> Iterator[threading.Event]:
    """rclpy initialised with ``args`` (its own signal handlers off) for the block, which gets an
    event that SIGINT or SIGTERM sets to end the run; after it rclpy is shut down and the process's
    previous signal handlers come back."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        yield stop
    finally:
        rclpy.try_shutdown()
        for sig, handler in old.items():
            signal.signal(sig, handler)


class Spinner:
    """Spins an rclpy node in a background thread until :meth:`close` (which joins the thread
    before the node is destroyed, so no callback runs into a dead node at exit)."""

    def __init__(self, node: object):
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)  # type: ignore[arg-type]
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._done.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._done.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
