"""Ground-truth observation of the world and the metrics of SPEC §5, one step at a time.

Every engine scores with these functions (the fused kernel inlines them, the stepped engine calls
the batched form), so outcomes are comparable whatever the sensing, controller or plant.

An episode's running metrics live in one float vector ``sc`` of length ``score_size(W)``: the
first ``N_METRICS`` entries are the reported metrics, then bookkeeping (settle and stall clocks,
the start centroid, the steps since the last progress and how many of them had the formation split
around an obstacle) up to ``N_SCORE``, then for a goal with W waypoints the least squared distance
of the centroid to each waypoint so far. Outcome codes in ``sc[M_STATUS]``: ``core.types.ST_*``.

Waypoints (goal ``waypoints``; the arrays are empty for a point goal): ``M_PATH_DEV_SQ`` is the
largest squared distance of the centroid from the goal polyline (start centroid → waypoints in
order) over the run, and an episode that settles at the final goal with an intermediate waypoint
the centroid never came within ``P.WAYPOINT_RADIUS`` of ends as ``waypoint`` instead of success:
the experiment asked for the whole path, not only its end.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812
from omniform.control.reference import path_point
from omniform.core.types import (
    ST_COLLISION,
    ST_FORMATION,
    ST_RUNNING,
    ST_STALLED,
    ST_SUCCESS,
    ST_TIMEOUT,
    ST_TRAPPED,
    ST_WAYPOINT,
)
from omniform.simulation.trap import TRAP_SHARE, TRAP_STILL, split_around_obstacle
from omniform.world.geometry import KIND_SEGMENT, segments_cross

(
    M_STATUS,
    M_TIME_TO_GOAL,
    M_MIN_CLEARANCE,
    M_MIN_SEPARATION,
    M_EF_SUMSQ,
    M_SAMPLES,
    M_EF_MAX,
    M_EF_FINAL,
    M_END_TIME,
    M_EVENT_X,
    M_EVENT_Y,
    M_PATH_DEV_SQ,
    N_METRICS,
) = range(13)
S_SINCE, S_BEST, S_BEST_T, S_START_X, S_START_Y, S_STILL_N, S_SPLIT_N, N_SCORE = range(
    N_METRICS, N_METRICS + 8
)


def score_size(n_waypoints: int) -> int:
    """Length of an episode's score vector for a goal with ``n_waypoints`` waypoints (0: a point goal)."""
    return N_SCORE + int(n_waypoints)


def goal_waypoints(waypoints: object) -> np.ndarray:
    """(W, 2) the goal's waypoints as the scorer reads them; (0, 2) for a point goal (None)."""
    if waypoints is None:
        return np.zeros((0, 2))
    return np.ascontiguousarray(np.asarray(waypoints, dtype=np.float64).reshape(-1, 2))


def waypoints_missed(sc: np.ndarray, n_waypoints: int, radius: float) -> int:
    """Intermediate waypoints (all but the last) the centroid never came within ``radius`` of."""
    if n_waypoints < 2:
        return 0
    d2 = np.asarray(sc[N_SCORE : N_SCORE + n_waypoints - 1])
    return int(np.sum(d2 > radius * radius))


@njit(cache=True, nogil=True, error_model="numpy")
def segment_dist2(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Squared distance (m²) of the point (px, py) from the segment (ax, ay)–(bx, by)."""
    dx = bx - ax
    dy = by - ay
    den = dx * dx + dy * dy
    t = 0.0
    if den > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / den))
    ex = px - ax - t * dx
    ey = py - ay - t * dy
    return ex * ex + ey * ey


@njit(cache=True, nogil=True, error_model="numpy")
def track_waypoints(first: bool, cx: float, cy: float, goal_path: np.ndarray, sc: np.ndarray) -> None:
    """One step of the waypoint metrics for the centroid (cx, cy): the largest squared deviation from
    the goal polyline (the start centroid, recorded at the ``first`` step, then ``goal_path`` (W, 2))
    and the least squared distance to each waypoint, kept in ``sc``.

    Not IR-inlined into the step (``score_step`` is): a point goal never calls it, and the fused
    kernel's inlined body stays as it was (the kernel speed lesson of ``simulation.kernel``).
    """
    if first:
        sc[S_START_X] = cx
        sc[S_START_Y] = cy
    ax = sc[S_START_X]
    ay = sc[S_START_Y]
    dev = np.inf
    for k in range(goal_path.shape[0]):
        bx = goal_path[k, 0]
        by = goal_path[k, 1]
        dev = min(dev, segment_dist2(cx, cy, ax, ay, bx, by))
        d2 = (cx - bx) * (cx - bx) + (cy - by) * (cy - by)
        if d2 < sc[N_SCORE + k]:
            sc[N_SCORE + k] = d2
        ax = bx
        ay = by
    if dev > sc[M_PATH_DEV_SQ]:
        sc[M_PATH_DEV_SQ] = dev


@njit(cache=True, nogil=True, error_model="numpy")
def missed_any(sc: np.ndarray, n_waypoints: int, radius: float) -> bool:
    """Whether the centroid never came within ``radius`` of an intermediate waypoint (all but the last)."""
    r2 = radius * radius
    for k in range(n_waypoints - 1):  # noqa: SIM110 (a plain loop for numba)
        if sc[N_SCORE + k] > r2:
            return True
    return False


@njit(cache=True, inline="always", error_model="numpy")
def score_init(sc: np.ndarray) -> None:
    """Reset one episode's score vector ``sc`` (N_SCORE,)."""
    sc[:] = 0.0
    sc[M_STATUS] = ST_RUNNING
    sc[M_TIME_TO_GOAL] = np.nan
    sc[M_MIN_CLEARANCE] = np.inf
    sc[M_MIN_SEPARATION] = np.inf
    sc[M_EVENT_X] = np.nan
    sc[M_EVENT_Y] = np.nan
    sc[S_SINCE] = -1.0
    sc[S_BEST] = np.inf
    for k in range(N_SCORE, sc.shape[0]):
        sc[k] = np.inf


@njit(cache=True, inline="always", error_model="numpy")
def score_step(
    step: int,
    p: np.ndarray,
    p_old: np.ndarray,
    cp: np.ndarray,
    near: tuple[Any, ...],
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    dstar0: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray],
    ref_min: float,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    goal_path: np.ndarray,
    prm: np.ndarray,
    sc: np.ndarray,
    dist_err: np.ndarray,
) -> bool:
    """Score the state at ``step`` (after ``simulation.near.observe_world``); True while the episode goes on.

    Collisions (body disc of ``RADIUS`` against obstacle boundaries, wall crossings between
    steps, robot–robot overlap), clearance and separation minima, the formation error e_f
    (SPEC §5), the Table 5.3 distance errors to robot 0 (``dist_err`` (N, 2): sum and sum of
    squares, row 0 unused), the deviation from the goal polyline and the closest approach to each
    waypoint, success (centroid within tolerance of the final goal for the settle time with
    e_f ≤ tolerance, reference at its end, every intermediate waypoint passed; else ``waypoint``),
    stall (no progress for ``STALL_TIME``) and, for :func:`score_finish`'s ``trapped``, the steps
    since the last progress and those of them with the formation split around an obstacle
    (:func:`omniform.simulation.trap.split_around_obstacle`).

    Args:
        near: the robots near each robot (``simulation.near.robot_pairs`` with a cutoff of at
            least two body radii).
        ref_min: the least advanced robot reference arc length (a path is done when all are).
        goal_path: (W, 2) the goal's waypoints, (0, 2) for a point goal (:func:`goal_waypoints`);
            ``sc`` then has ``score_size(W)`` entries.
        dstar0: (N,) desired distance of each robot to robot 0.
        survivors: (fail_step (N,), score_from (N, K), dofs (N, 2)) of ``comms.plan.LinkPlan`` and
            the desired offsets p*_cen − p*_i: once a robot is dead (step ≥ its fail_step) the
            episode is judged on the others — the centroid is their mean of p_i + (p*_cen − p*_i)
            (where the whole formation's centroid would be), e_f runs over the scored edges between
            them (a slot counts from its score_from step); a dead body still collides.
    """
    cx, cy = _centroid(step, p, survivors)
    collided = _contacts(step, p, p_old, cp, near, kinds, segs, seg_range, off, prm, sc)
    return judge_step(
        step, cx, cy, collided, p, cp, kinds, circles, segs, seg_range, off, nbr, nbr_cnt, desired_rel,
        dstar0, survivors, ref_min, ref_path, ref_cum, goal_path, prm, sc, dist_err,
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def judge_step(
    step: int, cx: float, cy: float, collided: bool, p: np.ndarray, cp: np.ndarray, kinds: np.ndarray,
    circles: np.ndarray, segs: np.ndarray, seg_range: np.ndarray, off: np.ndarray, nbr: np.ndarray,
    nbr_cnt: np.ndarray, desired_rel: np.ndarray, dstar0: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray], ref_min: float, ref_path: np.ndarray,
    ref_cum: np.ndarray, goal_path: np.ndarray, prm: np.ndarray, sc: np.ndarray, dist_err: np.ndarray,
) -> bool:  # fmt: skip
    """The rest of :func:`score_step` once the centroid (cx, cy) it judges the goal on and the
    step's contacts (``collided``, the minima already in ``sc``) are known: the formation and
    distance errors, the waypoints, the outcome and the trap's evidence; True while the episode
    goes on. Arguments as :func:`score_step`'s."""
    t = step * prm[P.DT]
    ef = _shape_errors(step, p, nbr, nbr_cnt, desired_rel, dstar0, survivors, sc, dist_err)
    sc[M_END_TIME] = t
    n_wp = goal_path.shape[0]
    if n_wp > 0:
        track_waypoints(step == 0, cx, cy, goal_path, sc)
    if collided:
        sc[M_STATUS] = ST_COLLISION
        sc[M_EVENT_X] = cx
        sc[M_EVENT_Y] = cy
        return False
    if not _goal_and_stall(t, cx, cy, ef, ref_min, ref_path, ref_cum, n_wp, prm, sc):
        return False
    # the trap's evidence for score_finish: steps since the last progress, and those split
    sc[S_STILL_N] += 1.0
    if split_around_obstacle(p, cp, kinds, circles, segs, seg_range, off, prm) >= 0:
        sc[S_SPLIT_N] += 1.0
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _contacts(
    step: int,
    p: np.ndarray,
    p_old: np.ndarray,
    cp: np.ndarray,
    near: tuple[Any, ...],
    kinds: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    prm: np.ndarray,
    sc: np.ndarray,
) -> bool:
    """Clearance and separation minima into ``sc``; True on a collision: a body disc of ``RADIUS``
    overlapping an obstacle boundary, a wall crossed between steps, or two bodies overlapping.
    Pairs from the ``near`` lists; where they hold none and no closer pair was seen before, the
    least separation of all pairs (exact either way)."""
    n = p.shape[0]
    radius = prm[P.RADIUS]
    min_clear, collided = obstacle_contacts(step, p, p_old, cp, kinds, segs, seg_range, off, radius, sc)
    min_sep = sc[M_MIN_SEPARATION]
    idx, dist, cnt = near[0], near[1], near[2]
    listed = 0
    for i in range(n):
        for k in range(cnt[i]):
            if idx[i, k] > i:
                listed += 1
                sep = dist[i, k]
                if sep < min_sep:
                    min_sep = sep
                if radius > 0.0 and sep < 2.0 * radius:
                    collided = True
    if listed == 0 and n > 1 and min_sep > near[6][0]:  # every pair farther than the lists' cutoff
        for i in range(n):
            for j in range(i + 1, n):
                min_sep = min(min_sep, math.sqrt((p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2))
    sc[M_MIN_CLEARANCE] = min_clear
    sc[M_MIN_SEPARATION] = min_sep
    return collided


@njit(cache=True, inline="always", error_model="numpy")
def obstacle_contacts(
    step: int,
    p: np.ndarray,
    p_old: np.ndarray,
    cp: np.ndarray,
    kinds: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    radius: float,
    sc: np.ndarray,
) -> tuple[float, bool]:
    """The obstacle half of :func:`_contacts`: the least clearance so far with this step's (from
    ``cp``, bodies of ``radius``) and whether a body overlaps an obstacle or crossed a wall since
    the last step (p_old → p). ``sc`` is read, not written."""
    min_clear = sc[M_MIN_CLEARANCE]
    collided = False
    for i in range(p.shape[0]):
        for k in range(kinds.shape[0]):
            clear = cp[i, k, 2] - radius
            if clear < min_clear:
                min_clear = clear
            if clear < 0.0:
                collided = True
            if step > 0 and kinds[k] == KIND_SEGMENT:
                s0 = seg_range[k, 0]
                ox = off[k, 0]
                oy = off[k, 1]
                if segments_cross(
                    p_old[i, 0], p_old[i, 1], p[i, 0], p[i, 1],
                    segs[s0, 0] + ox, segs[s0, 1] + oy, segs[s0, 2] + ox, segs[s0, 3] + oy,
                ):
                    collided = True
                    min_clear = min(min_clear, -radius)
    return min_clear, collided


@njit(cache=True, inline="always", error_model="numpy")
def _centroid(
    step: int, p: np.ndarray, survivors: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[float, float]:
    """The centroid the goal is judged on: the mean of p (N, 2) while every robot lives, then the
    survivors' mean of p_i + (p*_cen − p*_i) (``score_step``)."""
    fail_step, _, dofs = survivors
    n = p.shape[0]
    cx = 0.0
    cy = 0.0
    dead = 0
    for i in range(n):
        if step >= fail_step[i]:
            dead += 1
    if dead == 0:
        for i in range(n):
            cx += p[i, 0] / n
            cy += p[i, 1] / n
        return cx, cy
    for i in range(n):
        if step < fail_step[i]:
            cx += (p[i, 0] + dofs[i, 0]) / (n - dead)
            cy += (p[i, 1] + dofs[i, 1]) / (n - dead)
    return cx, cy


@njit(cache=True, inline="always", error_model="numpy")
def _shape_errors(
    step: int,
    p: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    dstar0: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray],
    sc: np.ndarray,
    dist_err: np.ndarray,
) -> float:
    """The formation error e_f (SPEC §5) of this step over the scored edges between live robots
    (``score_step``) into the running metrics, and the Table 5.3 distance errors to robot 0 into
    ``dist_err``; returns e_f."""
    fail_step, score_from, _ = survivors
    n = p.shape[0]
    acc = 0.0
    n_edges = 0
    for i in range(n):
        if step >= fail_step[i]:
            continue
        for k in range(nbr_cnt[i]):
            j = nbr[i, k]
            if j > i and step >= score_from[i, k] and step < fail_step[j]:
                ex_ = p[j, 0] - p[i, 0] - desired_rel[i, k, 0]
                ey_ = p[j, 1] - p[i, 1] - desired_rel[i, k, 1]
                acc += ex_ * ex_ + ey_ * ey_
                n_edges += 1
    ef = math.sqrt(acc / max(n_edges, 1))
    sc[M_EF_SUMSQ] += ef * ef
    sc[M_EF_MAX] = max(sc[M_EF_MAX], ef)
    sc[M_EF_FINAL] = ef
    sc[M_SAMPLES] += 1
    for j in range(1, n):
        err = abs(math.sqrt((p[0, 0] - p[j, 0]) ** 2 + (p[0, 1] - p[j, 1]) ** 2) - dstar0[j])
        dist_err[j, 0] += err
        dist_err[j, 1] += err * err
    return ef


@njit(cache=True, inline="always", error_model="numpy")
def _goal_and_stall(
    t: float,
    cx: float,
    cy: float,
    ef: float,
    ref_min: float,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    n_wp: int,
    prm: np.ndarray,
    sc: np.ndarray,
) -> bool:
    """Success (the centroid (cx, cy) within tolerance of the final goal for the settle time with
    e_f ≤ tolerance, the reference at its end, every intermediate waypoint passed; else
    ``waypoint``) and stall (no progress for ``STALL_TIME``); True while the episode goes on."""
    total = ref_cum[ref_cum.shape[0] - 1]
    gx = ref_path[ref_path.shape[0] - 1, 0]
    gy = ref_path[ref_path.shape[0] - 1, 1]
    to_goal = math.sqrt((cx - gx) ** 2 + (cy - gy) ** 2)
    in_goal = to_goal <= prm[P.GOAL_TOL] and ref_min >= total - 1e-9
    if in_goal:
        if sc[S_SINCE] < 0.0:
            sc[S_SINCE] = t
        if t - sc[S_SINCE] >= prm[P.SETTLE] - 1e-12 and ef <= prm[P.FORM_TOL]:
            if n_wp > 1 and missed_any(sc, n_wp, prm[P.WAYPOINT_RADIUS]):
                # at the goal, but a waypoint on the way was never reached: the path was not driven
                sc[M_STATUS] = ST_WAYPOINT
                sc[M_EVENT_X] = cx
                sc[M_EVENT_Y] = cy
                return False
            sc[M_STATUS] = ST_SUCCESS
            sc[M_TIME_TO_GOAL] = sc[S_SINCE]
            return False
    else:
        sc[S_SINCE] = -1.0
    rx0, ry0 = path_point(ref_path, ref_cum, ref_min)
    progress = (total - ref_min) + math.sqrt((cx - rx0) ** 2 + (cy - ry0) ** 2)
    if progress < sc[S_BEST] - prm[P.STALL_PROGRESS]:
        sc[S_BEST] = progress
        sc[S_BEST_T] = t
        sc[S_STILL_N] = 0.0
        sc[S_SPLIT_N] = 0.0
    elif not in_goal and t - sc[S_BEST_T] > prm[P.STALL_TIME]:
        sc[M_STATUS] = ST_STALLED
        sc[M_EVENT_X] = cx
        sc[M_EVENT_Y] = cy
        return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def score_finish(sc: np.ndarray, p: np.ndarray, prm: np.ndarray) -> None:
    """Close an episode: one that ran to the horizon is ``timeout``, or ``formation`` if it settled
    at the goal but never within the formation tolerance; then a ``timeout`` or ``stalled`` episode
    whose centroid made no progress for ``min(TRAP_STILL, stall_time)`` before its end, with the
    formation split around an obstacle in at least ``TRAP_SHARE`` of those steps, is ``trapped``
    (the counts come from :func:`score_step`). ``p`` (N, 2): the episode's last positions."""
    n = p.shape[0]
    if sc[M_STATUS] == ST_RUNNING:
        sc[M_STATUS] = ST_TIMEOUT
        if sc[S_SINCE] >= 0.0 and sc[M_END_TIME] - sc[S_SINCE] >= prm[P.SETTLE] - 1e-12:
            sc[M_STATUS] = ST_FORMATION
        cx = 0.0
        cy = 0.0
        for i in range(n):
            cx += p[i, 0] / n
            cy += p[i, 1] / n
        sc[M_EVENT_X] = cx
        sc[M_EVENT_Y] = cy
    status = sc[M_STATUS]
    if status != ST_TIMEOUT and status != ST_STALLED:
        return
    if sc[M_END_TIME] - sc[S_BEST_T] < min(TRAP_STILL, prm[P.STALL_TIME]) - 1e-9:
        return
    if sc[S_SPLIT_N] >= TRAP_SHARE * max(sc[S_STILL_N], 1.0):
        sc[M_STATUS] = ST_TRAPPED


def formation_constants(desired: np.ndarray) -> np.ndarray:
    """(N,) desired distances to robot 0 (desired: (N, 2) p*), for :func:`score_step`."""
    dstar0 = np.sqrt(np.sum((desired - desired[0]) ** 2, axis=1))
    dstar0[0] = 0.0
    return dstar0
