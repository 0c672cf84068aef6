"""The bridge's lockstep bookkeeping: whose answer to a scan or an odometry tick it still waits for.

Free of ROS (the node's callbacks call it), so the rules are plain: after a scan the bridge waits for
every *live* agent to answer it (its ``zeta`` stamped with the scan's time, or its next ``cmd_vel``
from an agent that publishes no ``zeta``); after an odometry tick for every agent that answered
the previous tick with its ``motion`` broadcast of that time. An agent that does not answer within
the timeout is dropped from the wait and rejoins with its next answer; a robot that died
(``comms.failures``, :meth:`Lockstep.retire`) is dropped for good.
"""

from __future__ import annotations

import threading
import time

from omniform.deploy.ros2.bridge_stats import BridgeStats

__all__ = ["Lockstep"]


class Lockstep:
    """Who has answered the last scan and the last tick (N robots).

    Args:
        n: number of robots.
        stats: where the scan → answer latencies (s) and the missed answers are counted.

    Attributes:
        cond: the condition the node holds while it publishes, waits or steps the simulation, and the
            callbacks hold while they record an answer.
    """

    def __init__(self, n: int, stats: BridgeStats):
        self.stats = stats
        self.cond = threading.Condition()
        self.pending: set[int] = set()
        self.live: set[int] = set(range(n))
        self.sent_wall = [0.0] * n
        self.scan_stamp = -1  # ns of the scan being answered
        self.by_zeta: set[int] = set()  # agents whose scan answers are their zeta
        self.tick_pending: set[int] = set()
        self.tick_live: set[int] = set()  # agents that answer ticks with their motion broadcast
        self.tick_stamp = 0.0
        self.retired: set[int] = set()  # robots that died: never waited for again

    def retire(self, i: int) -> None:
        """Robot i died (``comms.failures``): no scan or tick waits for it from now on."""
        with self.cond:
            self.retired.add(i)
            for waiting in (self.pending, self.live, self.tick_pending, self.tick_live):
                waiting.discard(i)
            self.cond.notify_all()

    def _answered(self, i: int, now: float) -> None:
        if i in self.retired:
            return
        if i in self.pending:
            self.stats.scan_latency[i].append(now - self.sent_wall[i])
            self.pending.discard(i)
        self.live.add(i)
        self.cond.notify_all()

    def on_cmd(self, i: int, now: float) -> None:
        """Robot i's ``cmd_vel`` arrived at wall time ``now`` (``cond`` held)."""
        if i not in self.by_zeta:
            self._answered(i, now)

    def on_zeta(self, i: int, stamp_ns: int) -> None:
        """Robot i's ``zeta`` stamped ``stamp_ns`` arrived: the answer to the scan of that stamp."""
        now = time.perf_counter()
        with self.cond:
            self.by_zeta.add(i)
            if stamp_ns == self.scan_stamp:
                self._answered(i, now)

    def on_motion(self, i: int, t: float) -> None:
        """Robot i's ``motion`` broadcast of its time t (s) arrived."""
        with self.cond:
            if t >= self.tick_stamp - 1e-6 and i not in self.retired:
                self.tick_pending.discard(i)
                self.tick_live.add(i)
                self.cond.notify_all()

    def scan_sent(self, stamp_ns: int) -> None:
        """A scan stamped ``stamp_ns`` goes out now to every robot (``cond`` held)."""
        self.pending.clear()
        self.pending.update(self.live)
        self.scan_stamp = stamp_ns
        now = time.perf_counter()
        for i in range(len(self.sent_wall)):
            self.sent_wall[i] = now

    def tick_sent(self, t: float) -> None:
        """An odometry tick of time t (s) goes out now."""
        with self.cond:
            self.tick_stamp = t
            self.tick_pending.clear()
            self.tick_pending.update(self.tick_live)

    def wait_scan(self, timeout: float, stop: threading.Event) -> None:
        """Wait (``cond`` held) for the answers to the last scan, at most ``timeout`` wall seconds."""
        self._wait(self.pending, timeout, self.live, self.stats.missed, stop)

    def wait_tick(self, timeout: float, stop: threading.Event) -> None:
        """Wait for the answers to the last tick, at most ``timeout`` wall seconds."""
        with self.cond:
            self._wait(self.tick_pending, timeout, self.tick_live, self.stats.ticks_missed, stop)

    def _wait(
        self, waiting: set[int], timeout: float, alive: set[int], missed: list[int], stop: threading.Event
    ) -> None:
        """Until ``waiting`` is empty or ``timeout``; who did not answer is dropped from ``alive``
        until it answers again."""
        deadline = time.perf_counter() + timeout
        while waiting and not stop.is_set():
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            self.cond.wait(left)
        for i in waiting:
            missed[i] += 1
            alive.discard(i)
