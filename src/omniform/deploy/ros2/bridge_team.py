"""What the bridge reports of robots that die: when each one died (the scenario's ``comms.failures``,
which ``omniform ros launch --kill`` adds to the bridge's scenario), when the agents declared it
dead (their status' ``team`` entry, :mod:`~omniform.deploy.ros2.team_view`), when the team rewired,
stood still and moved again. Free of ROS: the bridge node feeds it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from omniform.comms.plan import failed_by
from omniform.deploy.ros2.bridge_sim import BridgeSim

__all__ = ["TeamReport"]

#: m/s below which a robot counts as standing still, and above which as moving again
STILL = 0.005
MOVING = 0.02


class TeamReport:
    """The deaths of one bridge run.

    Args:
        sim: the bridge's simulation (its scenario's ``comms.failures``).

    Attributes:
        failures: (robot, at) of every configured death, in the order of ``at``.
        declared: robot → (t, by): the earliest declaration any agent reported, and who made it.
        rewired: agent → the time it switched to the reduced graph (s).
        stopped_at: when every survivor stood still after the first declaration (s, None: not yet).
        moving_again_at: when a survivor moved again after that (s, None: not yet).
    """

    def __init__(self, sim: BridgeSim):
        self.sim = sim
        fails = sim.scenario.comms.failures
        self.failures = sorted(((int(f.robot), float(f.at)) for f in fails), key=lambda x: (x[1], x[0]))
        self.declared: dict[int, tuple[float, int]] = {}
        self.rewired: dict[int, float] = {}
        self.stopped_at: float | None = None
        self.moving_again_at: float | None = None
        self._due = list(self.failures)

    def due(self, t: float) -> list[int]:
        """The robots whose failure time came by t and were not told yet (each once)."""
        out = [r for r, at in self._due if at <= t + 1e-9]
        self._due = [(r, at) for r, at in self._due if at > t + 1e-9]
        return out

    def on_status(self, robot: int, team: Any) -> None:
        """Agent ``robot``'s status ``team`` entry (malformed entries are skipped)."""
        if not isinstance(team, dict):
            return
        dead = team.get("dead")
        for key, v in (dead.items() if isinstance(dead, dict) else ()):
            try:
                r, t, by = int(key), float(v["t"]), int(v["by"])
            except (KeyError, TypeError, ValueError):
                continue
            if math.isfinite(t) and (r not in self.declared or t < self.declared[r][0]):
                self.declared[r] = (t, by)
        at = team.get("rewired_at")
        if isinstance(at, int | float) and robot not in self.rewired:
            self.rewired[robot] = float(at)

    def on_step(self, t: float, speed: np.ndarray) -> None:
        """The robots' true speeds (N,) at time t: after the first declaration, when the survivors
        stood still and when they moved again."""
        if not self.declared or self.moving_again_at is not None:
            return
        gone = {r for r, _ in self.failures} | set(self.declared)
        alive = [i for i in range(len(speed)) if i not in gone]
        if not alive:
            return
        if self.stopped_at is None:
            if t >= min(d for d, _ in self.declared.values()) and float(speed[alive].max()) < STILL:
                self.stopped_at = t
        elif float(speed[alive].max()) > MOVING:
            self.moving_again_at = t

    def summary(self) -> dict[str, Any]:
        """The run summary's ``ros.team`` entry (times in s)."""
        return {
            "failures": [{"robot": r, "at": at} for r, at in self.failures],
            "declared_dead": [
                {"robot": r, "t": round(t, 3), "by": by} for r, (t, by) in sorted(self.declared.items())
            ],
            "rewired_at": {str(i): round(t, 3) for i, t in sorted(self.rewired.items())},
            "stopped_at": None if self.stopped_at is None else round(self.stopped_at, 3),
            "moving_again_at": None if self.moving_again_at is None else round(self.moving_again_at, 3),
        }

    def result_keys(self, end_time: float) -> dict[str, Any]:
        """The per-episode keys the simulators give a run with failures (``robots_failed``,
        ``robots_declared_dead``, ``rewired_at``: the first agent that rewired), for a run that
        ended at ``end_time``; none without failures or declarations."""
        if not self.failures and not self.declared:
            return {}
        c = self.sim.setup.compiled
        return {
            "robots_failed": failed_by(c.links, end_time, self.sim.dt),
            "robots_declared_dead": len(self.declared),
            "rewired_at": round(min(self.rewired.values()), 3) if self.rewired else None,
        }
