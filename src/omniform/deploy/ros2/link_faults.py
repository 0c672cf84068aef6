"""The scenario's ``comms`` loss and delay applied to what one ROS 2 agent hears from its teammates.

On a real network the loss and delay are the network's; in tests and rehearsals on a clean one
(localhost DDS, the bridge's simulation) an agent whose scenario has a ``comms`` section applies the
same model as the simulators (``omniform.comms``, docs/comms.md) to every message it receives from a
teammate — ζ and halt level, the DWA velocity, the centroid estimate, the relayed motion rows:

* loss per directed link (sender → this robot, one link per message kind): independent with
  probability ``loss``, or with ``burst`` the Gilbert–Elliott chain, P(bad→good) = 1/burst and
  P(good→bad) = loss/(burst (1 − loss)), whose stationary loss rate is ``loss``;
* delay: a message heard at t is handed to the agent from t + ``delay`` + U(0, ``jitter``) on, at
  the agent's first callback (odometry, scan, control tick) at or after that time; held messages
  may overtake each other with jitter, as in the simulators (the agent keeps the newest stamp).

The draws come from a generator seeded with (``sim.seed``, robot), so a rehearsal repeats.

Robot failures (``comms.failures``): from its ``at``, everything this agent hears from a failed
robot is dropped (counted as ``silenced``), whatever the loss and delay, so a failed robot falls
silent at once even for the messages already on their way. The failed robot's own agent stops
publishing at ``at`` as well (``AgentCore.silent``), and the bridge brakes its body
(docs/ros2.md, "A robot that dies").
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

__all__ = ["LinkFaults"]


class LinkFaults:
    """Loss and delay on one agent's incoming links.

    Args:
        comms: the scenario's ``comms`` section (``config.comms.CommsConfig``).
        robot: this robot's index; seed: the scenario's ``sim.seed``.

    Attributes:
        on: whether anything is applied (loss, burst, delay, jitter or failures set).
        failed: robot → the time (s) from which it is dead (``comms.failures``).
        heard, lost: messages offered and dropped by the loss model; silenced: messages from a
            failed robot dropped; ``held``: how many wait for their time.
    """

    def __init__(self, comms: Any, robot: int, seed: int):
        self.loss = float(comms.loss)
        self.burst = None if comms.burst is None else float(comms.burst)
        self.delay = float(comms.delay)
        self.jitter = float(comms.jitter)
        self.failed = {int(f.robot): float(f.at) for f in comms.failures}
        self.lossy = bool(self.loss > 0 or self.burst is not None or self.delay > 0 or self.jitter > 0)
        self.on = self.lossy or bool(self.failed)
        self._rng = np.random.default_rng([int(seed), int(robot)])
        self._bad: dict[Hashable, bool] = {}
        self._queue: list[tuple[float, int, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self.heard = 0
        self.lost = 0
        self.silenced = 0

    @property
    def held(self) -> int:
        return len(self._queue)

    def _dropped(self, link: Hashable) -> bool:
        """Whether the next message on ``link`` is lost (and the link's chain advanced)."""
        u = float(self._rng.random())
        if self.burst is None:
            return u < self.loss
        bad = self._bad.get(link, False)
        if bad:
            bad = not u < 1.0 / self.burst
        else:
            bad = self.loss > 0 and u < self.loss / (self.burst * (1.0 - self.loss))
        self._bad[link] = bad
        return bad

    def dead(self, robot: int, t: float) -> bool:
        """Whether ``robot`` has failed by time t (``comms.failures``)."""
        return t >= self.failed.get(int(robot), float("inf"))

    def offer(self, link: tuple[Hashable, int], now: float, deliver: Callable[[], None]) -> None:
        """A message heard at ``now`` on ``link`` = (kind, sender): ``deliver()`` now, later, or never."""
        if self.dead(link[1], now):
            self.silenced += 1
            return
        self.heard += 1
        if self._dropped(link):
            self.lost += 1
            return
        due = now + self.delay + (float(self._rng.uniform(0.0, self.jitter)) if self.jitter > 0 else 0.0)
        if due <= now:
            deliver()
            return
        heapq.heappush(self._queue, (due, next(self._order), link[1], deliver))

    def release(self, now: float) -> None:
        """Hand over every held message whose time has come (oldest due first); one whose sender
        failed meanwhile is dropped."""
        while self._queue and self._queue[0][0] <= now:
            _, _, sender, deliver = heapq.heappop(self._queue)
            if self.dead(sender, now):
                self.silenced += 1
            else:
                deliver()

    def status(self) -> dict[str, int] | None:
        """The status' ``comms`` entry (None when nothing is applied; ``silenced`` only with failures)."""
        if not self.on:
            return None
        out = {"heard": self.heard, "lost": self.lost, "held": self.held}
        if self.failed:
            out["silenced"] = self.silenced
        return out
