"""What one ROS 2 agent knows of its teammates' deaths, and the graph it runs on after them.

The simulators' rule (docs/comms.md, "A robot that dies") with local information only:

* **Detection.** A graph neighbour that was heard and then falls silent for ``neighbour_timeout``
  is *declared dead* by this robot (a neighbour never heard at all is not: it may not be up yet,
  and the robot stops with ``neighbour_lost`` until it is heard).
* **News.** Every agent broadcasts the robots it knows dead (``/<prefix><i>/dead``: rows robot, t,
  by — the earliest declaration it knows of and the robot that made it, :meth:`TeamView.rows`)
  and takes in its graph neighbours' lists (:meth:`TeamView.merge`), so the news spreads along
  the graph, one message per hop.
* **Hold.** The robot holds still until t + ``comms.rewire_hold`` with t the earliest declaration
  it knows of: every robot that heard the news in time resumes at the same moment.
* **Rewiring.** The dead robots' edges are dropped and the rule's edges added
  (``comms.plan.rewire_edges``, the deaths taken in the order of their declaration times); every
  survivor keeps its desired position p*_i, so the reduced formation is the old one minus the dead.

A robot declared dead stays dead for the run (its messages are ignored; its body stays an obstacle
the teammates' lidars see). A robot that hears it has been declared dead stops for good.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from omniform.comms.plan import rewire_edges
from omniform.config import Scenario
from omniform.config.comms import FailureConfig

__all__ = ["DEAD_FIELDS", "TeamView"]

#: the columns of a ``dead`` broadcast row
DEAD_FIELDS = ("robot", "t", "by")


class TeamView:
    """Robot ``robot``'s knowledge of the team (see the module docstring).

    Args:
        scenario: the validated scenario (its formation graph and ``comms.rewire_hold``).
        robot: this robot's index.
        enabled: whether the team rewires (the reactive law); False keeps the old rule, a silent
            neighbour stops the robot until it is heard again (``neighbour_lost``).

    Attributes:
        dead: robot → (t, by): the earliest declaration of its death known here (s) and who made it.
        rewired_at: when this robot first switched to a reduced graph (s, None: never).
        version: counts the changes of :attr:`dead` (the node broadcasts each change at once).
    """

    def __init__(self, scenario: Scenario, robot: int, enabled: bool):
        self.scenario = scenario
        self.robot = int(robot)
        self.n = scenario.n_robots
        self.enabled = bool(enabled)
        self.hold = float(scenario.comms.rewire_hold)
        f = scenario.formation
        self._edges = [(int(i), int(j)) for i, j in f.edge_list()]
        self._weights = [float(w) for w in f.weight_array()]
        self.dead: dict[int, tuple[float, int]] = {}
        self.rewired_at: float | None = None
        self.version = 0

    # --- what it learns ------------------------------------------------------------------------

    def learn(self, robot: int, t: float, by: int) -> bool:
        """Robot ``robot`` declared dead at time t by robot ``by``; True when this is news (a new
        death, or an earlier declaration of a known one)."""
        robot = int(robot)
        old = self.dead.get(robot)
        if not self.enabled or not 0 <= robot < self.n or (old is not None and old[0] <= t):
            return False
        self.dead[robot] = (float(t), int(by))
        self.version += 1
        return True

    def merge(self, rows: Any) -> bool:
        """A teammate's ``dead`` broadcast: rows (D, 3) of :data:`DEAD_FIELDS`; rows that are not
        finite, name no robot of the team or no time ≥ 0 are skipped. True when anything was news.

        Raises:
            ValueError: ``rows`` is not a (D, 3) array of numbers.
        """
        a = np.asarray(rows, dtype=np.float64)
        if a.size == 0:
            return False
        a = a.reshape(-1, len(DEAD_FIELDS)) if a.ndim == 1 and a.size % len(DEAD_FIELDS) == 0 else a
        if a.ndim != 2 or a.shape[1] != len(DEAD_FIELDS):
            raise ValueError(f"a dead broadcast is rows of {DEAD_FIELDS}, got shape {a.shape}")
        news = False
        for r, t, by in a:
            if not (math.isfinite(r) and math.isfinite(t) and math.isfinite(by)) or t < 0:
                continue
            if r != int(r) or by != int(by) or not 0 <= by < self.n:
                continue
            news |= self.learn(int(r), float(t), int(by))
        return news

    # --- what follows ---------------------------------------------------------------------------

    def rows(self) -> np.ndarray:
        """(D, 3) the ``dead`` broadcast: every robot known dead, its declaration time and who made it."""
        out = [(float(r), t, float(by)) for r, (t, by) in sorted(self.dead.items())]
        return np.asarray(out, dtype=np.float64).reshape(-1, len(DEAD_FIELDS))

    @property
    def me_dead(self) -> bool:
        """Whether the team declared this robot dead."""
        return self.robot in self.dead

    @property
    def hold_until(self) -> float:
        """The end of the hold (s): the latest declaration known + ``rewire_hold`` (−inf: none)."""
        return max((t + self.hold for t, _ in self.dead.values()), default=-math.inf)

    def holding(self, t: float) -> bool:
        """Whether the team holds still at time t while it rewires."""
        return t < self.hold_until

    def added(self) -> list[tuple[int, int, int]]:
        """(i, j, dead) for every edge the rewiring rule adds for the deaths known here
        (``comms.plan.rewire_edges``, in the order of their declaration times) between robots
        still alive (an added edge to a robot that died later is dropped with its other edges)."""
        if not self.dead:
            return []
        fails = [
            FailureConfig(robot=r, at=max(t, 0.0))
            for r, (t, _) in sorted(self.dead.items(), key=lambda x: (x[1][0], x[0]))
        ]
        s = self.scenario
        rule = rewire_edges(s.model_copy(update={"comms": s.comms.model_copy(update={"failures": fails})}))
        return [(a, b, d) for a, b, d in rule if a not in self.dead and b not in self.dead]

    def graph(self) -> tuple[list[tuple[int, int]], list[float]]:
        """The edges (i, j) and weights of the graph the survivors run on: the scenario's without
        the dead robots' edges, plus the rule's (weight 1)."""
        if not self.dead:
            return list(self._edges), list(self._weights)
        pairs = zip(self._edges, self._weights, strict=True)
        keep = [(e, w) for e, w in pairs if e[0] not in self.dead and e[1] not in self.dead]
        every = keep + [((a, b), 1.0) for a, b, _ in self.added()]
        return [e for e, _ in every], [w for _, w in every]

    def report(self) -> dict[str, Any]:
        """The status' ``team`` entry."""
        return {
            "dead": {str(r): {"t": round(t, 3), "by": by} for r, (t, by) in sorted(self.dead.items())},
            "hold_until": None if not self.dead else round(self.hold_until, 3),
            "rewired_at": None if self.rewired_at is None else round(self.rewired_at, 3),
            "added_edges": [[a, b] for a, b, _ in self.added()],
        }
