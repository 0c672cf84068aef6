"""The DWA's reference paths and the global planner around them (Python, outside the compiled step).

The per-robot step (:mod:`.step`) takes the current reference path as input. Where it comes from
differs by driver, which is why the planning stays here:

* the batch part (:mod:`.batch`) plans once per episode, for all its robots, from the episode's
  true start centroid; with lidar sensing it merges every robot's obstacle points into one map per
  episode and re-plans from the mean of the robots' centroid estimates;
* the agent (:mod:`.agent`) plans for its one robot, from ``start`` or its own first centroid
  estimate; with lidar sensing on the map of the points it sensed itself.

Without ``planning.enabled`` both use the straight lines through the goal points.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.control.dwa.path import arc_lengths, pad_paths, pad_stops, stop_lengths
from omniform.planning.scenario import goal_points, straight_reference, warn_unreachable


def initial_reference(
    scenario: Scenario, planner: Any, start: np.ndarray, episode: int | None = None
) -> tuple[np.ndarray, bool]:
    """(P, 2) the first centroid reference from ``start`` (2,) and whether the goal is reachable:
    the planner's path if there is a planner, else the straight lines through the goal points (also
    the stand-in, after the warning, when the planner finds no path)."""
    if planner is None:
        return straight_reference(scenario, start).points, True
    path = planner.plan(start, goal_points(scenario))
    if path is None:
        warn_unreachable(scenario, start, episode)
        return straight_reference(scenario, start).points, False
    return path.points, True


def remaining_goals(scenario: Scenario, goal_cum: np.ndarray, done: float) -> np.ndarray:
    """Goal points not yet passed at progress ``done`` (m) along the scenario's goal polyline (arc
    lengths ``goal_cum``); the last one always."""
    g = goal_points(scenario)
    keep = goal_cum >= done - 1e-9 if len(g) == len(goal_cum) else np.ones(len(g), dtype=bool)
    keep[-1] = True
    return g[keep]


class PathTable:
    """E reference paths as the padded tables the compiled step reads (one per episode in the batch
    part, one in the agent).

    Args:
        paths: E polylines (P_e, 2); goals: (W, 2) the goal points they were planned through (the
            intermediate ones are the paths' stops, ``path.stop_lengths``).

    Attributes:
        paths: (E, P, 2) padded by repeating the last point; cums: (E, P) arc lengths (padding
            repeats the last); counts: (E,) vertices; stops: (E, Q) stop arc lengths (+inf
            padding); n_stops: (E,). A longer path widens the tables, they never shrink.
    """

    def __init__(self, paths: list[np.ndarray], goals: np.ndarray) -> None:
        self.paths, self.cums, self.counts = pad_paths(paths)
        self.stops, self.n_stops = pad_stops([stop_lengths(p, goals) for p in paths])

    def set(self, e: int, points: np.ndarray, goals: np.ndarray) -> None:
        """Row e's new path ``points`` (P, 2), planned through ``goals`` (W, 2)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        width = self.paths.shape[1]
        if len(p) > width:
            grow = len(p) - width
            self.paths = np.concatenate([self.paths, np.repeat(self.paths[:, -1:], grow, axis=1)], axis=1)
            self.cums = np.concatenate([self.cums, np.repeat(self.cums[:, -1:], grow, axis=1)], axis=1)
        cum = arc_lengths(p)
        self.paths[e, : len(p)] = p
        self.paths[e, len(p) :] = p[-1]
        self.cums[e, : len(p)] = cum
        self.cums[e, len(p) :] = cum[-1]
        self.counts[e] = len(p)
        st = stop_lengths(p, goals)
        if len(st) > self.stops.shape[1]:
            grow = len(st) - self.stops.shape[1]
            self.stops = np.concatenate([self.stops, np.full((len(self.counts), grow), np.inf)], axis=1)
        self.stops[e] = np.inf
        self.stops[e, : len(st)] = st
        self.n_stops[e] = len(st)

    def path(self, e: int) -> np.ndarray:
        """(P_e, 2) row e's path (a copy, m)."""
        return self.paths[e, : self.counts[e]].copy()

    def length(self, e: int) -> float:
        """Row e's path length (m)."""
        return float(self.cums[e, self.counts[e] - 1])
