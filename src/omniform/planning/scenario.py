"""Planning for a scenario: the formation footprint, the grid, and the centroid reference path.

Both controllers use this: DWA for its path and goal terms, the reactive controller (when the
planner engages, ``planning.engage``) as the moving reference its group term tracks, so the
formation follows the path around concave obstacles and through mazes instead of stalling in front of them.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from omniform.config import Scenario
from omniform.config.planning import FOOTPRINT_MARGIN
from omniform.planning.grid import GridFrame, world_bounds
from omniform.planning.planner import GlobalPlanner, PlannedPath
from omniform.world.world import World

log = logging.getLogger("omniform.planning")


def footprint_radius(scenario: Scenario) -> float:
    """Radius of the disc around the formation centroid that covers every robot body (m).

    ``controller.dwa.footprint`` if set, else max_i ‖p*_i − mean(p*)‖ + robots.radius.
    """
    fp = scenario.controller.dwa.footprint
    if fp is not None:
        return float(fp)
    d = np.asarray(scenario.formation.positions, dtype=float)
    return float(np.hypot(*(d - d.mean(axis=0)).T).max()) + float(scenario.robots.radius) + FOOTPRINT_MARGIN


def inflation_radius(scenario: Scenario) -> float:
    """C-space inflation of the planner: ``planning.inflation`` or the footprint, plus the margin (m)."""
    p = scenario.planning
    base = footprint_radius(scenario) if p.inflation is None else float(p.inflation)
    return base + float(p.margin)


def goal_points(scenario: Scenario) -> np.ndarray:
    """(W, 2) the points the centroid must pass: the goal, or every waypoint in order."""
    return np.asarray(scenario.goal.points, dtype=np.float64).reshape(-1, 2)


def planning_frame(scenario: Scenario, world: World, starts: np.ndarray) -> GridFrame:
    """The planning grid: ``planning.bounds`` or the padded box around starts, goals and obstacles."""
    p = scenario.planning
    if p.bounds is not None:
        lo = np.asarray(p.bounds[0], dtype=float)
        hi = np.asarray(p.bounds[1], dtype=float)
    else:
        pts = np.concatenate([np.asarray(starts, dtype=float).reshape(-1, 2), goal_points(scenario)])
        lo, hi = world_bounds(world, pts, float(p.padding))
    return GridFrame.covering(lo, hi, float(p.resolution))


def make_planner(
    scenario: Scenario, world: World, starts: np.ndarray, observed: bool, inflation: float | None = None
) -> GlobalPlanner:
    """A planner on the world's static obstacles, or (``observed``) on the points robots report; its
    C-space inflation is ``inflation`` (m) or :func:`inflation_radius`. On the points robots
    report, where the margin leaves no path it plans with the footprint alone
    (``GlobalPlanner``'s ``fallback``)."""
    p = scenario.planning
    frame = planning_frame(scenario, world, starts)
    infl = inflation_radius(scenario) if inflation is None else float(inflation)
    return GlobalPlanner(
        frame,
        infl,
        algorithm=p.algorithm,
        smooth=bool(p.smooth),
        world=None if observed else world,
        snap_goal=max(float(scenario.goal.tolerance), math.sqrt(2.0) * frame.resolution),
        fallback=infl - float(p.margin) if observed and inflation is None else None,
    )


def straight_reference(scenario: Scenario, start: np.ndarray) -> PlannedPath:
    """The reference without a planner: straight lines from the start through the goal points."""
    return PlannedPath.from_points(
        np.vstack([np.asarray(start, dtype=float).reshape(1, 2), goal_points(scenario)])
    )


def warn_unreachable(scenario: Scenario, start: np.ndarray, episode: int | None = None) -> None:
    """The warning for a goal the formation cannot reach (logged to stderr by the CLI)."""
    where = f" (episode {episode})" if episode is not None else ""
    log.warning(
        "%s: no collision-free path for the formation (footprint %.2f m) from (%.2f, %.2f) to the goal%s; "
        "ending the episode as 'unreachable'",
        scenario.name,
        inflation_radius(scenario),
        float(start[0]),
        float(start[1]),
        where,
    )


def plan_reference(
    scenario: Scenario, world: World, start: np.ndarray, inflation: float | None = None
) -> PlannedPath | None:
    """The planned centroid reference from ``start`` (2,) on the world's static obstacles, or None
    when the goal cannot be reached (for a footprint of radius ``inflation``, default the formation's)."""
    starts = np.asarray(start).reshape(1, 2)
    planner = make_planner(scenario, world, starts, observed=False, inflation=inflation)
    return planner.plan(np.asarray(start, dtype=float), goal_points(scenario))


class UnreachableGoalError(ValueError):
    """No collision-free path for the formation footprint from the start to the goal."""


def planned_reference(scenario: Scenario, world: World, start: np.ndarray) -> np.ndarray:
    """(P, 2) the planned centroid reference for the reactive controller's group term.

    Raises:
        UnreachableGoalError: the goal cannot be reached (after the warning on the log).
    """
    path = plan_reference(scenario, world, np.asarray(start, dtype=float))
    if path is None:
        raise UnreachableGoalError(
            f"{scenario.name}: the goal cannot be reached by the formation (footprint "
            f"{inflation_radius(scenario):.2f} m): no collision-free path"
        )
    return path.points
