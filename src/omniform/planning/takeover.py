"""The planner taking over from the controller when its team stalls (``planning.takeover``).

``planning.enabled: auto`` decides once, before the run, on the static map (:mod:`planning.engage`):
with the straight line to the goal free for the formation footprint, the reactive controller (or
the DWA) runs alone. Its team can still stall on the way — a moving obstacle that parks in front
of it and turns a free line into a dead end, a walker that herds it against a wall. Then, in
either engine (the fused kernel, the stepped engine), the planner takes over: when the team's
centroid has made no progress (``success.stall_progress``, the measure of the stall stop: what is
left of its reference plus its distance to the reference point) for ``planning.takeover``
seconds, a shortest C-space path from the centroid through the goal points it has not reached yet
becomes the team's reference (:func:`plan_from`): on the static obstacles and the moving ones
where they are at that instant (what the robots see then), inflated by the footprint like the
planner of ``enabled: true``; when no path exists with the moving obstacles, on the static ones
alone. Every robot restarts its reference at the path's start (the reactive law also its group
PID, whose integral wound up while it stalled; the DWA its progress along the path it follows);
the stall clock restarts. At most :data:`MAX_TAKEOVERS` per episode; an attempt that finds no path
leaves the reference as it was and the stall stop ends the episode as before.

The planner is a team-level service (as the DWA's planner, from the robots' centroid): it watches the
formation's progress and hands it a path; the robots still act on their local observations only.
An episode that never stalls that long runs exactly as with ``enabled: false`` (same trajectories).
Units: metres, seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import step as R  # noqa: N812
from omniform.planning.engage import PlanningDecision
from omniform.planning.grid import cspace_from_world
from omniform.planning.search import cost_to_go, descend, shortcut
from omniform.simulation import scoring as S  # noqa: N812
from omniform.world.geometry import KIND_CIRCLE, closest_on_obstacle
from omniform.world.world import World

#: takeovers per episode at most (an attempt that finds no path counts)
MAX_TAKEOVERS = 3
#: the largest planning grid a takeover uses (cells): each attempt copies it and runs Dijkstra on it
MAX_CELLS = 2_000_000
#: how far (m) the centroid may lie from a free C-space cell for the path to start there (as
#: ``planning.planner.plan_path``'s start snap)
SNAP_START = 2.0
#: the frame entries of the tables: lower-left corner, cell size, the blocking distance of a moving
#: obstacle (footprint + res/√2) and the start snap radius
X0, Y0, RES, BLOCK, SNAP = range(5)


def takeover_after(scenario: Scenario, decision: PlanningDecision) -> float | None:
    """The takeover time (s) for a scenario as set (before ``planning.engage.resolve_planning``) and
    its decision: ``planning.takeover`` with ``enabled: auto`` and the straight line free, for the
    reactive controller or the DWA; None otherwise (planning already engaged, or never asked for,
    or a controller of a plugin)."""
    p = scenario.planning
    if p.enabled != "auto" or decision.engaged or decision.reason != "line free":
        return None
    if scenario.controller.type not in ("reactive", "dwa") or p.takeover is None:
        return None
    return float(p.takeover)


def no_tables() -> tuple[Any, ...]:
    """The kernel's takeover tables when no takeover is armed."""
    return (
        np.zeros((1, 1), dtype=np.bool_), np.zeros(5), np.zeros((1, 2)), np.zeros((1, 2), dtype=np.int64),
        np.zeros(1, dtype=np.bool_),
    )


def takeover_tables(scenario: Scenario, world: World) -> tuple[Any, ...] | None:
    """``(free, frame, goals, goal_cells, moving)`` for :func:`plan_from`, or None when no path could
    ever be planned (a goal point with no free cell near it) or the grid is too large.

    free: (H, W) bool the static C-space of the footprint (``planning.grid.cspace_from_world``) on
    the planning grid of the nominal start (``planning.scenario.planning_frame``: the same for every
    episode of any batch); frame: (5,) see :data:`X0`…; goals: (G, 2) the goal points; goal_cells:
    (G, 2) int their free cells (snapped as the planner's); moving: (K,) bool the moving obstacles.
    """
    from omniform.planning.planner import nearest_free
    from omniform.planning.scenario import goal_points, inflation_radius, planning_frame

    start = np.asarray(scenario.robots.start, dtype=float).mean(axis=0)
    frame = planning_frame(scenario, world, start[None, :])
    if frame.shape[0] * frame.shape[1] > MAX_CELLS:
        return None
    inflation = inflation_radius(scenario)
    cs = cspace_from_world(world, frame, inflation)
    goals = goal_points(scenario)
    snap = max(float(scenario.goal.tolerance), math.sqrt(2.0) * frame.resolution)
    cells = []
    for g in goals:
        cell = nearest_free(cs, g, snap)
        if cell is None:
            return None
        cells.append(cell)
    res = frame.resolution
    fr = np.array([frame.x0, frame.y0, res, inflation + res / math.sqrt(2.0), SNAP_START])
    return (
        np.ascontiguousarray(cs.free), fr, np.ascontiguousarray(goals, dtype=np.float64),
        np.asarray(cells, dtype=np.int64).reshape(-1, 2), np.asarray(world.moving, dtype=np.bool_),
    )


class References:
    """Every episode's centroid reference for the stepped engine: ``paths`` (B, P, C) and ``cums``
    (B, P), each episode's polyline and arc lengths, all the compiled one until the planner takes
    over an episode (:meth:`set`); a shorter path is padded with its last vertex (a zero-length
    tail that ``control.reference.path_point`` reads as the end)."""

    def __init__(self, path: np.ndarray, cum: np.ndarray, episodes: int) -> None:
        # copies, always writable: for one episode the broadcast view needs no copy and is read-only,
        # which numba compiles as another signature (after a warm-up of one episode, the first
        # lidar run of more compiled its stepping calls for 16 s)
        p = np.asarray(path, dtype=np.float64)
        self.paths = np.broadcast_to(p, (episodes, *p.shape)).copy()
        q = np.asarray(cum, dtype=np.float64)
        self.cums = np.broadcast_to(q, (episodes, *q.shape)).copy()

    def set(self, b: int, path: np.ndarray, cum: np.ndarray) -> None:
        """Episode b's reference becomes ``path`` (M, 2) with arc lengths ``cum`` (M,)."""
        m = path.shape[0]
        if m > self.paths.shape[1]:  # grow every episode's table, padding with its own end
            grow = m - self.paths.shape[1]
            self.paths = np.concatenate([self.paths, np.repeat(self.paths[:, -1:], grow, axis=1)], axis=1)
            self.cums = np.concatenate([self.cums, np.repeat(self.cums[:, -1:], grow, axis=1)], axis=1)
        self.paths[b, :m, :2] = path
        self.paths[b, m:, :2] = path[-1]
        self.cums[b, :m] = cum
        self.cums[b, m:] = cum[-1]


@njit(cache=True, nogil=True, error_model="numpy")
def due(t: float, active: np.ndarray, sc: np.ndarray, since: np.ndarray, taken: np.ndarray, take: float,
        out: np.ndarray) -> bool:
    """Which running episodes the planner takes over at time t: their team made no progress for
    longer than ``take`` s (since the later of its last progress and ``since`` (B,), the last
    takeover) and fewer than :data:`MAX_TAKEOVERS` attempts were made (``taken`` (B, 3), the
    kernel's record); into ``out`` (B,) bool; True if any. The stepped engine's rule, one step at a
    time (``simulation.stepper``) or in its compiled calls (``simulation.stretch``)."""
    anyone = False
    for b in range(sc.shape[0]):
        stalled = t - max(sc[b, S.S_BEST_T], since[b]) > take
        out[b] = active[b] and stalled and taken[b, 0] + taken[b, 2] < MAX_TAKEOVERS
        anyone = anyone or out[b]
    return anyone


def episode_summary(taken: np.ndarray) -> dict[str, Any]:
    """An episode's takeover keys from the kernel's (3,) record: ``takeovers`` (paths the planner
    handed over), ``takeover_time_s`` (the first, s; None without one) and ``takeover_no_path``
    (attempts that found no path)."""
    first = float(taken[1])
    return {
        "takeovers": int(taken[0]),
        "takeover_time_s": None if math.isnan(first) else round(first, 4),
        "takeover_no_path": int(taken[2]),
    }


@njit(cache=True, nogil=True, error_model="numpy")
def hand_over(
    tables: tuple[Any, ...], step: int, p: np.ndarray, state: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray], sc: np.ndarray, goal_path: np.ndarray,
    prm: np.ndarray, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray, seg_range: np.ndarray,
    off: np.ndarray, taken: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One takeover of the reactive controller at ``step`` (the fused kernel's): :func:`plan_takeover`,
    and on success the robots' reactive state table (N, STATE_SIZE) restarted on the path."""
    path, cum = plan_takeover(tables, step, p, survivors, sc, goal_path, prm, kinds, circles, segs, seg_range,
                              off, taken)  # fmt: skip
    if path.shape[0] > 0:
        R.restart_reference(state)
    return path, cum


@njit(cache=True, nogil=True, error_model="numpy")
def take_over(
    tables: tuple[Any, ...], step: int, p: np.ndarray, state: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray], sc: np.ndarray, goal_path: np.ndarray,
    prm: np.ndarray, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray, seg_range: np.ndarray,
    off: np.ndarray, taken: np.ndarray, ref_path: np.ndarray, ref_cum: np.ndarray, take_after: float,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A fused kernel's takeover at ``step`` (:func:`hand_over`, arguments as there) and what its
    episode goes on with: the reference (the planned path and its arc lengths, or ``ref_path``,
    ``ref_cum`` when none was found), the stall time after which the next takeover comes (inf
    once ``MAX_TAKEOVERS`` attempts were made) and the time its stall clock starts from (s)."""
    path, cum = hand_over(
        tables, step, p, state, survivors, sc, goal_path, prm, kinds, circles, segs, seg_range, off, taken
    )
    if path.shape[0] > 0:
        ref_path, ref_cum = path, cum
    if taken[0] + taken[2] >= MAX_TAKEOVERS:
        take_after = math.inf
    return ref_path, ref_cum, take_after, step * prm[P.DT]


@njit(cache=True, nogil=True, error_model="numpy")
def plan_takeover(
    tables: tuple[Any, ...], step: int, p: np.ndarray, survivors: tuple[np.ndarray, np.ndarray, np.ndarray],
    sc: np.ndarray, goal_path: np.ndarray, prm: np.ndarray, kinds: np.ndarray, circles: np.ndarray,
    segs: np.ndarray, seg_range: np.ndarray, off: np.ndarray, taken: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One takeover at ``step`` (either engine, any controller): the path from the centroid of p (N, 2)
    (as :func:`plan_from`; (0, …) when none), and on success the episode's stall clock restarted;
    ``taken`` (3,) counts it (the run summary's :func:`episode_summary` record). The controller
    restarts its own state on the path (``take_over``)."""
    t = step * prm[P.DT]
    cx, cy = centroid_at(step, p, survivors)
    first = first_goal(sc, goal_path.shape[0], prm[P.WAYPOINT_RADIUS])
    path, cum = plan_from(tables, cx, cy, first, kinds, circles, segs, seg_range, off)
    if path.shape[0] == 0:
        taken[2] += 1.0
        return path, cum
    restart_stall(sc, t)
    taken[0] += 1.0
    if taken[0] == 1.0:
        taken[1] = t
    return path, cum


@njit(cache=True, nogil=True, error_model="numpy")
def centroid_at(
    step: int, p: np.ndarray, survivors: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[float, float]:
    """The centroid the goal is judged on at ``step`` (:func:`score_step`'s; p (N, 2))."""
    return S._centroid(step, p, survivors)


@njit(cache=True, nogil=True, error_model="numpy")
def first_goal(sc: np.ndarray, n_waypoints: int, radius: float) -> int:
    """The index of the first goal point the centroid has not come within ``radius`` of: of the
    intermediate waypoints (all but the last) of a goal with ``n_waypoints``, else the last (0 for a
    point goal)."""
    r2 = radius * radius
    for k in range(n_waypoints - 1):
        if sc[S.N_SCORE + k] > r2:
            return k
    return max(n_waypoints - 1, 0)


@njit(cache=True, nogil=True, error_model="numpy")
def restart_stall(sc: np.ndarray, t: float) -> None:
    """The stall clock and the trap's evidence of one episode started again at time t (s): its
    progress is measured along a new reference from then on (``planning.takeover``)."""
    sc[S.S_BEST] = np.inf
    sc[S.S_BEST_T] = t
    sc[S.S_STILL_N] = 0.0
    sc[S.S_SPLIT_N] = 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def _block_moving(
    free: np.ndarray, fr: np.ndarray, moving: np.ndarray, kinds: np.ndarray, circles: np.ndarray,
    segs: np.ndarray, seg_range: np.ndarray, off: np.ndarray,
) -> None:
    """Mark blocked in ``free`` every cell whose centre lies within the footprint (plus res/√2) of a
    moving obstacle at its displacement ``off`` (K, 2)."""
    h, w = free.shape
    res = fr[RES]
    reach = fr[BLOCK]
    for k in range(kinds.shape[0]):
        if not moving[k]:
            continue
        ox = off[k, 0]
        oy = off[k, 1]
        s0 = seg_range[k, 0]
        s1 = seg_range[k, 1]
        if kinds[k] == KIND_CIRCLE:
            lo_x = circles[k, 0] + ox - circles[k, 2]
            hi_x = circles[k, 0] + ox + circles[k, 2]
            lo_y = circles[k, 1] + oy - circles[k, 2]
            hi_y = circles[k, 1] + oy + circles[k, 2]
        else:
            lo_x = hi_x = segs[s0, 0] + ox
            lo_y = hi_y = segs[s0, 1] + oy
            for s in range(s0, s1):
                for a in (0, 2):
                    lo_x = min(lo_x, segs[s, a] + ox)
                    hi_x = max(hi_x, segs[s, a] + ox)
                    lo_y = min(lo_y, segs[s, a + 1] + oy)
                    hi_y = max(hi_y, segs[s, a + 1] + oy)
        c0 = max(0, math.floor((lo_x - reach - fr[X0]) / res))
        c1 = min(w - 1, math.floor((hi_x + reach - fr[X0]) / res))
        r0 = max(0, math.floor((lo_y - reach - fr[Y0]) / res))
        r1 = min(h - 1, math.floor((hi_y + reach - fr[Y0]) / res))
        for r in range(r0, r1 + 1):
            y = fr[Y0] + (r + 0.5) * res
            for c in range(c0, c1 + 1):
                x = fr[X0] + (c + 0.5) * res
                _, _, d = closest_on_obstacle(x, y, kinds[k], circles[k], segs, s0, s1, ox, oy)
                if d <= reach:
                    free[r, c] = False


@njit(cache=True, nogil=True, error_model="numpy")
def _nearest_free(free: np.ndarray, fr: np.ndarray, x: float, y: float) -> tuple[int, int]:
    """The free cell whose centre is nearest to (x, y) within the snap radius, or (−1, −1)."""
    h, w = free.shape
    res = fr[RES]
    c0 = math.floor((x - fr[X0]) / res)
    r0 = math.floor((y - fr[Y0]) / res)
    if 0 <= r0 < h and 0 <= c0 < w and free[r0, c0]:
        return r0, c0
    k = math.ceil(fr[SNAP] / res) + 1
    best = fr[SNAP]
    br = -1
    bc = -1
    for r in range(max(0, r0 - k), min(h, r0 + k + 1)):
        for c in range(max(0, c0 - k), min(w, c0 + k + 1)):
            if free[r, c]:
                d = math.hypot(fr[X0] + (c + 0.5) * res - x, fr[Y0] + (r + 0.5) * res - y)
                if d <= best:
                    best = d
                    br = r
                    bc = c
    return br, bc


@njit(cache=True, nogil=True, error_model="numpy")
def _path_on(
    free: np.ndarray, fr: np.ndarray, goals: np.ndarray, goal_cells: np.ndarray, first: int, x: float,
    y: float,
) -> np.ndarray:
    """(P, 2) the shortest path on ``free`` from (x, y) through goals[first:], shortcut by line of
    sight and joined at the exact points (``planning.planner.plan_path``); (0, 2) when none."""
    r, c = _nearest_free(free, fr, x, y)
    if r < 0:
        return np.zeros((0, 2))
    res = fr[RES]
    legs = [np.zeros((0, 2), dtype=np.int64)]
    for g in range(first, goals.shape[0]):
        gr = goal_cells[g, 0]
        gc = goal_cells[g, 1]
        if not free[gr, gc]:
            return np.zeros((0, 2))
        cells = descend(cost_to_go(free, gr, gc), r, c)
        if cells.shape[0] == 0:
            return np.zeros((0, 2))
        legs.append(shortcut(free, cells))
        r = gr
        c = gc
    size = 1
    for leg in legs:
        size += leg.shape[0] + 1
    pts = np.empty((size, 2))
    pts[0, 0] = x
    pts[0, 1] = y
    n = 1
    for a in range(1, len(legs)):
        keep = legs[a]
        for q in range(keep.shape[0]):
            pts[n, 0] = fr[X0] + (keep[q, 1] + 0.5) * res
            pts[n, 1] = fr[Y0] + (keep[q, 0] + 0.5) * res
            n += 1
        pts[n, 0] = goals[first + a - 1, 0]
        pts[n, 1] = goals[first + a - 1, 1]
        n += 1
    # drop repeated vertices (a start or goal on its own cell centre), as PlannedPath.from_points
    m = 1
    for q in range(1, n):
        if math.hypot(pts[q, 0] - pts[m - 1, 0], pts[q, 1] - pts[m - 1, 1]) > 1e-9:
            pts[m, 0] = pts[q, 0]
            pts[m, 1] = pts[q, 1]
            m += 1
    if m == 1:
        pts[1, 0] = pts[0, 0]
        pts[1, 1] = pts[0, 1]
        m = 2
    return pts[:m].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def plan_from(
    tables: tuple[Any, ...], x: float, y: float, first: int, kinds: np.ndarray, circles: np.ndarray,
    segs: np.ndarray, seg_range: np.ndarray, off: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The takeover reference from the centroid (x, y) through the goal points from index ``first``:
    (path (P, 2), its cumulative arc lengths (P,)), on the static C-space with the moving obstacles
    at ``off`` (K, 2) blocked, else on the static one alone; both (0, …) when there is no path.

    ``tables``: :func:`takeover_tables`' (free, frame, goals, goal_cells, moving)."""
    free0, fr, goals, goal_cells, moving = tables
    free = free0.copy()
    _block_moving(free, fr, moving, kinds, circles, segs, seg_range, off)
    path = _path_on(free, fr, goals, goal_cells, first, x, y)
    if path.shape[0] == 0:
        path = _path_on(free0, fr, goals, goal_cells, first, x, y)
    cum = np.zeros(path.shape[0])
    for q in range(1, path.shape[0]):
        dx = path[q, 0] - path[q - 1, 0]
        dy = path[q, 1] - path[q - 1, 1]
        cum[q] = cum[q - 1] + math.sqrt(dx * dx + dy * dy)
    return path, cum
