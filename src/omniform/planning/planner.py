"""The global planner: a shortest C-space path for the formation centroid through the goal points.

``plan_path`` plans on a given :class:`~omniform.planning.grid.CSpace`; :class:`GlobalPlanner`
holds the map (the world, or in lidar mode the obstacle points the robots have seen) and re-plans
when it changes. A start or goal point in a blocked cell is joined to the nearest free cell within
a snap radius (a formation that starts close to a wall must still get out); farther than that, or
with no connection, there is no path and the caller reports ``unreachable``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omniform.planning.grid import (
    CSpace,
    GridFrame,
    add_points,
    clearance_at,
    cspace_from_points,
    cspace_from_world,
    new_extents,
)
from omniform.planning.search import astar, cost_to_go, descend, shortcut
from omniform.world.world import World


@dataclass(frozen=True)
class PlannedPath:
    """A centroid path.

    Attributes:
        points: (P, 2) polyline in m from the start to the final goal (P ≥ 2).
        cum: (P,) arc length at each vertex in m.
        cells: (Q, 2) the grid cells it was built from (before shortcuts), start to goal.
    """

    points: np.ndarray
    cum: np.ndarray
    cells: np.ndarray

    @property
    def length(self) -> float:
        return float(self.cum[-1])

    @classmethod
    def from_points(cls, points: np.ndarray, cells: np.ndarray | None = None) -> PlannedPath:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        pts = pts[keep]
        if len(pts) == 1:
            pts = np.vstack([pts, pts])
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        c = np.zeros((0, 2), dtype=np.int64) if cells is None else np.asarray(cells, dtype=np.int64)
        return cls(np.ascontiguousarray(pts), cum, c)


def nearest_free(cspace: CSpace, point: np.ndarray, radius: float) -> tuple[int, int] | None:
    """The free cell whose centre is nearest to ``point`` within ``radius`` m, or None."""
    f = cspace.frame
    r0, c0 = f.cell_of(point)
    if f.contains((r0, c0)) and cspace.free[r0, c0]:
        return r0, c0
    k = math.ceil(radius / f.resolution) + 1
    rlo, rhi = max(0, r0 - k), min(f.shape[0], r0 + k + 1)
    clo, chi = max(0, c0 - k), min(f.shape[1], c0 + k + 1)
    if rlo >= rhi or clo >= chi:
        return None
    sub = cspace.free[rlo:rhi, clo:chi]
    if not sub.any():
        return None
    rr, cc = np.nonzero(sub)
    cx = f.x0 + (cc + clo + 0.5) * f.resolution
    cy = f.y0 + (rr + rlo + 0.5) * f.resolution
    d = np.hypot(cx - point[0], cy - point[1])
    best = int(np.argmin(d))
    if d[best] > radius:
        return None
    return int(rr[best] + rlo), int(cc[best] + clo)


def plan_cells(cspace: CSpace, start: tuple[int, int], goal: tuple[int, int], algorithm: str) -> np.ndarray:
    """(P, 2) shortest cell path from ``start`` to ``goal`` (both free); empty if none."""
    if algorithm == "astar":
        return astar(cspace.free, start[0], start[1], goal[0], goal[1])
    field = cost_to_go(cspace.free, goal[0], goal[1])
    return descend(field, start[0], start[1])


def plan_path(
    cspace: CSpace,
    start: np.ndarray,
    goals: np.ndarray,
    algorithm: str = "dijkstra",
    smooth: bool = True,
    snap_start: float = 2.0,
    snap_goal: float = 0.3,
) -> PlannedPath | None:
    """Shortest C-space path from ``start`` (2,) through every goal point ``goals`` (W, 2), or None.

    Each leg is planned on the grid, optionally shortened by line-of-sight shortcuts, and joined at
    the exact start and goal points (each within res/√2 of its free cell centre, hence safe).
    """
    f = cspace.frame
    pts: list[np.ndarray] = [np.asarray(start, dtype=float)]
    all_cells: list[np.ndarray] = []
    here = nearest_free(cspace, np.asarray(start, dtype=float), snap_start)
    if here is None:
        return None
    for g in np.asarray(goals, dtype=float).reshape(-1, 2):
        target = nearest_free(cspace, g, snap_goal)
        if target is None:
            return None
        cells = plan_cells(cspace, here, target, algorithm)
        if len(cells) == 0:
            return None
        all_cells.append(cells)
        keep = shortcut(cspace.free, cells) if smooth else cells
        centres = np.stack(
            [f.x0 + (keep[:, 1] + 0.5) * f.resolution, f.y0 + (keep[:, 0] + 0.5) * f.resolution], axis=1
        )
        pts.extend(centres)
        pts.append(g)
        here = target
    return PlannedPath.from_points(np.array(pts), np.concatenate(all_cells))


class GlobalPlanner:
    """A map and its current plan; re-plans when the map changes.

    Args:
        frame: the grid placement.
        inflation: footprint radius ρ plus margin (m).
        algorithm: ``dijkstra`` or ``astar``.
        smooth: shortcut the grid path.
        world: with a world the map is its static obstacles (fixed); without, the map is built from
            the points passed to :meth:`observe`: the cells they fall in, each with the box of its
            points (``grid.cspace_from_points``).
        fallback: on a map built from sensed points, the inflation (m) to plan with where
            ``inflation`` leaves no path: the footprint without the margin, which is a preference
            (an opening the margin leaves a hair of room in on the true map can close on a map of
            sensed points); None: none. Where that leaves no path either, the planner tries once
            more with res/√2 less, so that a path keeps the inflation at the cells' centres only:
            the points' noise (1 % of the range) is of that size, and an opening the true map
            leaves room in must not end the episode ``unreachable`` (the DWA's own costmap keeps
            the robots clear). Not used with a world.
    """

    def __init__(
        self,
        frame: GridFrame,
        inflation: float,
        algorithm: str = "dijkstra",
        smooth: bool = True,
        world: World | None = None,
        snap_goal: float = 0.3,
        fallback: float | None = None,
    ) -> None:
        self.frame = frame
        self.inflation = float(inflation)
        if world is None and fallback is not None:
            last = min(float(fallback), self.inflation) - frame.resolution / math.sqrt(2.0)
            self.fallbacks = tuple(x for x in (float(fallback), last) if 0.0 <= x < self.inflation)
        else:
            self.fallbacks = ()
        self.planned_with = self.inflation  # the inflation of the current path
        self.algorithm = algorithm
        self.smooth = smooth
        self.snap_goal = snap_goal
        self.from_world = world is not None
        self.occupied = np.zeros(frame.shape, dtype=bool)
        if world is not None:
            self.extents = np.zeros((4, 0, 0))
            self.cspace = cspace_from_world(world, frame, self.inflation)
        else:
            self.extents = new_extents(frame)
            self.cspace = self._sensed(self.inflation)
        self.dirty = False  # the map changed since the C-space was built
        self.unchecked = False  # the map changed since the path was planned or last checked
        self.path: PlannedPath | None = None
        self.replans = 0

    def _sensed(self, inflation: float) -> CSpace:
        """The C-space of the points observed so far for a footprint of radius ``inflation``."""
        return cspace_from_points(self.frame, self.occupied, self.extents, inflation)

    def observe(self, points: np.ndarray) -> bool:
        """Add obstacle points (P, 2) in world coordinates; True if the map changed (a cell became
        occupied or a cell's box of points grew)."""
        if self.from_world:
            return False
        if add_points(self.frame, points, self.occupied, self.extents):
            self.dirty = True
            self.unchecked = True
            return True
        return False

    def needs_replan(self) -> bool:
        """Whether the map changed in a way that can matter: a new obstacle on or near the path."""
        if self.path is None:
            return True
        if not self.unchecked:
            return False
        self.unchecked = False
        # the path sampled at half a cell: a sample within the inflation it was planned with of a
        # box of sensed points means the plan is no longer valid. Measured at the samples: their
        # cells' centres can lie res/√2 nearer, which re-planned valid paths (a formation between
        # two circles of the dense field turned back there and stalled)
        pts = self.path.points
        seg = np.diff(pts, axis=0)
        n = np.maximum(1, np.ceil(np.hypot(*seg.T) / (0.5 * self.frame.resolution)).astype(int))
        samples = np.concatenate(
            [pts[k] + np.linspace(0.0, 1.0, n[k], endpoint=False)[:, None] * seg[k] for k in range(len(seg))]
            + [pts[-1:]]
        )
        clear = clearance_at(self.frame, self.occupied, self.extents, samples, self.planned_with)
        return bool(np.any(clear <= self.planned_with))

    def plan(self, start: np.ndarray, goals: np.ndarray) -> PlannedPath | None:
        """Plan from ``start`` (2,) through ``goals`` (W, 2) on the current map and keep the result."""
        if self.dirty:
            self.cspace = self._sensed(self.inflation)
            self.dirty = False
        self.path = plan_path(
            self.cspace, start, goals, self.algorithm, self.smooth, snap_goal=self.snap_goal
        )
        self.planned_with = self.inflation
        for narrower in self.fallbacks:
            if self.path is not None:
                break
            cs = self._sensed(narrower)
            self.path = plan_path(cs, start, goals, self.algorithm, self.smooth, snap_goal=self.snap_goal)
            self.planned_with = narrower
        self.unchecked = False
        self.replans += 1
        return self.path
