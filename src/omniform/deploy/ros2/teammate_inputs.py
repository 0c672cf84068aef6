"""What one agent hears from its teammates: ζ with the halt level, the DWA velocity, the centroid
estimate, the motion broadcast and the ``dead`` broadcast — each through the scenario's ``comms``
loss, delay and failures first (:mod:`~omniform.deploy.ros2.link_faults`), checked, then handed to
the part that keeps it. A mixin of :class:`~omniform.deploy.ros2.core.AgentCore`, whose attributes
it uses (``link_faults``, ``links``, ``neighbours``, ``relay``, ``faults``, ``ignored``, ``team``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from omniform.deploy.ros2 import rewire
from omniform.deploy.ros2.input_check import MAX_COORD, zeta_problem
from omniform.deploy.ros2.motion import MOTION_FIELDS

if TYPE_CHECKING:
    from omniform.deploy.ros2.core import AgentCore
    from omniform.deploy.ros2.link_faults import LinkFaults
    from omniform.deploy.ros2.motion import MotionRelay
    from omniform.deploy.ros2.neighbour_links import NeighbourLinks
    from omniform.deploy.ros2.team_view import TeamView

__all__ = ["TeammateInputs"]


class TeammateInputs:
    """The teammates' messages into an agent (see the module docstring)."""

    link_faults: LinkFaults
    links: NeighbourLinks
    neighbours: list[int]
    relay: MotionRelay
    faults: dict[str, Any]
    ignored: dict[str, int]
    team: TeamView
    _now: float

    def _heard(self, kind: str, j: int, t: float | None, deliver: Any) -> None:
        """A teammate's message, through the scenario's ``comms`` loss and delay when it has any."""
        if not self.link_faults.on:
            deliver()
            return
        now = self._now if t is None or not math.isfinite(t) else max(self._now, float(t))
        self.link_faults.offer((kind, j), now, deliver)

    def on_neighbour_zeta(self, j: int, zx: float, zy: float, t: float, halt: float = 0.0) -> None:
        """Neighbour j's broadcast ζ_j, heard at time t, with its halt level (0 = moving). An
        invalid one (``input_check.zeta_problem``) is the ``neighbour_invalid`` fault until j's next
        valid one; a robot that is no graph neighbour is ignored. With a scenario ``comms`` loss or
        delay the message goes through it first (``link_faults.LinkFaults``)."""
        self._heard("zeta", j, t, lambda: self._zeta(j, zx, zy, t, halt))

    def _zeta(self, j: int, zx: float, zy: float, t: float, halt: float) -> None:
        if j not in self.neighbours:
            return
        w = zeta_problem(j, float(zx), float(zy), float(t), float(halt))
        if w is not None:
            self.faults[f"neighbour {j}"] = w
            return
        self.faults.pop(f"neighbour {j}", None)
        self.links.on_zeta(j, zx, zy, t, halt)

    def on_neighbour_dead(self, j: int, rows: Any, t: float | None = None) -> None:
        """Neighbour j's ``dead`` broadcast heard at time t: the robots it knows dead
        (``team_view.DEAD_FIELDS`` rows; ``rewire.take_news``); malformed ones are counted ignored."""
        self._heard("dead", j, t, lambda: self._dead_news(j, rows))

    def _dead_news(self, j: int, rows: Any) -> None:
        self.ignored["dead_rows"] += int(not rewire.take_news(cast("AgentCore", self), j, rows))

    def dead_rows(self) -> np.ndarray:
        """(D, 3) the ``dead`` broadcast of this robot (``team_view.TeamView.rows``)."""
        return self.team.rows()

    def on_neighbour_dwa(self, j: int, vx: float, vy: float) -> None:
        """Neighbour j's broadcast DWA velocity v_j^dwa (world frame, m/s; DWA's agreement term)."""
        if j in self.neighbours:
            self._heard("dwa", j, None, lambda: self.links.on_dwa(j, vx, vy))

    def on_neighbour_centroid(self, j: int, cx: float, cy: float) -> None:
        """Neighbour j's centroid estimate x_j (consensus source); one that is not finite or beyond
        ``input_check.MAX_COORD`` counts as none (the law then uses its own)."""
        self._heard("centroid", j, None, lambda: self._centroid(j, cx, cy))

    def _centroid(self, j: int, cx: float, cy: float) -> None:
        if j not in self.neighbours:
            return
        ok = math.isfinite(cx) and math.isfinite(cy) and max(abs(cx), abs(cy)) <= MAX_COORD
        self.ignored["centroids"] += int(not ok)
        self.links.on_centroid(j, cx if ok else math.nan, cy if ok else math.nan)

    def on_motion(self, rows: np.ndarray, t: float | None = None) -> None:
        """A graph neighbour's motion broadcast heard at time t (``motion.MotionRelay.on_motion``);
        a message that is not rows of 7 numbers is ignored (counted in the status)."""
        if not self.link_faults.on:  # the sender's link is looked up only when faults apply
            self._motion(rows, t)
            return
        self._heard("motion", self._sender(rows), t, lambda: self._motion(rows, t))

    @staticmethod
    def _sender(rows: Any) -> int:
        """The robot that sent a motion message (its first row's robot field), −1 if unreadable."""
        try:
            return int(np.asarray(rows, dtype=np.float64).reshape(-1)[0])
        except (TypeError, ValueError, IndexError, OverflowError):
            return -1

    def _motion(self, rows: np.ndarray, t: float | None) -> None:
        try:
            a = np.asarray(rows, dtype=np.float64)
        except (TypeError, ValueError):
            a = np.zeros((0, 1))
        width = len(MOTION_FIELDS)
        if a.ndim == 1 and a.size % width == 0:
            a = a.reshape(-1, width)
        if a.ndim != 2 or a.shape[1] != width:
            self.ignored["motion_rows"] += max(a.size // width, 1)
            return
        self.ignored["motion_rows"] += self.relay.on_motion(a, t)
