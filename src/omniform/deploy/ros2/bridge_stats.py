"""What the bridge measures, and its run summary: the engines' SPEC §4 object plus ``ros``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.experiments.summary import summary_dict
from omniform.planning.engage import decide
from omniform.simulation.engine import BatchResult

if TYPE_CHECKING:
    from omniform.deploy.ros2.bridge_team import TeamReport

__all__ = ["BridgeStats", "agent_gains", "run_summary"]


@dataclass
class BridgeStats:
    """What the bridge measured (wall-clock figures in s)."""

    wall_start: float = 0.0
    wall_end: float = 0.0
    sim_end: float = 0.0
    scan_latency: list[list[float]] = field(default_factory=list)  # per robot: scan publish → answer
    lag: list[float] = field(default_factory=list)  # per odometry tick: wall behind schedule
    counts: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)  # per robot: scans not answered in lockstep
    ticks_missed: list[int] = field(default_factory=list)  # per robot: ticks not answered in lockstep
    gains: dict[int, tuple[float, float]] = field(default_factory=dict)  # robot: its c_f, loop period

    @classmethod
    def for_robots(cls, n: int) -> BridgeStats:
        return cls(scan_latency=[[] for _ in range(n)], missed=[0] * n, ticks_missed=[0] * n)

    def count(self, topic: str, n: int = 1) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + n

    def summary(self, rate: float, odom_period: float) -> dict[str, Any]:
        """The ``ros`` entry of the run summary (latencies in ms)."""
        wall = max(self.wall_end - self.wall_start, 1e-9)
        lat = [np.asarray(x) * 1e3 for x in self.scan_latency]
        allv = np.concatenate(lat) if lat and any(len(x) for x in lat) else np.zeros(0)
        lag = np.asarray(self.lag)

        def q(a: np.ndarray, p: float) -> float | None:
            return round(float(np.percentile(a, p)), 3) if a.size else None

        return {
            "sim_time_s": round(self.sim_end, 3),
            "wall_time_s": round(wall, 3),
            "real_time_factor": round(self.sim_end / wall, 3),
            "requested_rate": rate,
            "scan_to_cmd_ms": {
                "median": q(allv, 50),
                "p95": q(allv, 95),
                "max": q(allv, 100),
                "samples": int(allv.size),
                "per_robot_median": [q(x, 50) for x in lat],
            },
            "odom_lag_ms": (
                {
                    "median": q(lag * 1e3, 50),
                    "p99": q(lag * 1e3, 99),
                    "max": q(lag * 1e3, 100),
                    "late_ticks": int((lag > odom_period).sum()),
                    "ticks": int(lag.size),
                }
                if rate > 0
                else None
            ),
            "messages_published": dict(sorted(self.counts.items())),
            "lockstep_missed": self.missed,
            "lockstep_ticks_missed": self.ticks_missed,
            "events": self.events,
        }


def agent_gains(sim: BridgeSim, stats: BridgeStats) -> dict[str, Any]:
    """The summary's ``gains`` (as ``control.gains.gains_used`` gives them for the engines): every
    ``controller.gains`` value as given, and per robot the formation gain ``c_f`` and the loop period
    it was bounded for as its agent reported them in its status (None: it never did)."""
    g: dict[str, Any] = sim.scenario.controller.gains.model_dump()
    told = [stats.gains.get(i) for i in range(sim.n)]
    g["c_f"] = [None if x is None else x[0] for x in told]
    g["loop_period_s"] = [None if x is None else x[1] for x in told]
    return g


def run_summary(
    sim: BridgeSim,
    stats: BridgeStats,
    rate: float,
    odom_rate: float,
    interrupted: bool = False,
    team: TeamReport | None = None,
) -> dict[str, Any]:
    """The run summary: ``experiments.summary.summary_dict`` of the episode (the keys ``omniform run
    --json`` prints, ``collided_robots`` among the result's entries, and with robots that died the
    simulators' ``robots_failed``, ``robots_declared_dead``, ``rewired_at``), ``backend: ros2``, and
    ``ros``: the bridge's measurements (:meth:`BridgeStats.summary`), the robots' final speeds and
    positions, and ``team`` (:meth:`bridge_team.TeamReport.summary`; None without a team report).
    The result is the engines' scorer's: with ``comms.failures`` judged on the survivors."""
    s = sim.scenario
    res = sim.result(interrupted)
    if team is not None:
        res.extras.update(team.result_keys(res.end_time))
    batch = BatchResult(
        str(s.name),
        str(s.controller.type),
        [res],
        stats.wall_end - stats.wall_start,
        gains=agent_gains(sim, stats),
        planning=decide(s).summary(s.planning.enabled),
    )
    out = summary_dict(batch)
    out["backend"] = "ros2"
    out["ros"] = {
        **stats.summary(rate, 1.0 / odom_rate),
        "final_speed": [round(float(v), 4) for v in np.hypot(sim.velocity[:, 0], sim.velocity[:, 1])],
        "final_position": [[round(float(x), 4) for x in p] for p in sim.position],
        "team": None if team is None else team.summary(),
    }
    return out
