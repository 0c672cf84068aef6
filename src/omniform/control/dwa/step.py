"""The DWA law's one per-robot step (eq. 3.12–3.14): the batch part and the agent call :func:`robot_step`.

u_i = u_i^f + u_push + s·u_i^dwa. Every step robot i, from its own observation only:

1. estimates the formation centroid from its neighbours' relative positions (for a robot it does
   not see, the desired offset p*_j − p*_i stands in): ĉ_i = p_i + (1/N) Σ_j est(p_j − p_i)
   (:func:`centroid_estimate`; ``controller.centroid`` applies to the reactive law only);
2. computes its formation term u_i^f (eq. 3.3) with its effective gain (``control.gains``) and the
   reactive law's robot–robot push u_push off teammates closer than ``robot_safe_distance``;
3. at a decision — its first step, then whenever the time since the last one comes nearest to
   ``controller.dwa.period`` (every round(period/dt) steps for a fixed dt) — advances its progress
   along the scenario's goal polyline (``ref_s``, which the scorer reads), stores its obstacle
   points in its memory ring (:mod:`.memory`), builds its costmap centred on ĉ_i (:mod:`.costmap`),
   locates ĉ_i on its reference path (:mod:`.path`), averages the DWA velocities its seen graph
   neighbours broadcast, and runs the DWA for the centroid with the formation footprint
   (:mod:`.rollout`), which gives u_i^dwa, held until the next decision;
4. scales u_i^dwa by the largest s in [0, 1] that keeps ‖u_i‖ ≤ ``actuator.max_speed``: each robot
   plans from its own sensing, so the robots' u^dwa differ a little, and clipping the sum as a
   whole would leave the formation term no authority when the DWA asks for full speed.

One robot's state is a row of ``STATE_SIZE`` floats (layout below). :func:`robot_step` reads
robot i's row of a state table and writes its next row into another, so a batch of robots that
broadcast their DWA velocity to each other can be stepped in any order (the driver gathers the
neighbours' broadcasts from the old table). The obstacle memory and the costmap work space are
robot i's own rows, updated in place. The reference path is an input: the global planner runs in
Python around the step (:mod:`.reference`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812
from omniform.control.dwa import params as D  # noqa: N812
from omniform.control.dwa.costmap import observation_field
from omniform.control.dwa.memory import remember
from omniform.control.dwa.path import goal_progress, locate
from omniform.control.dwa.rollout import choose
from omniform.control.reactive.terms import avoidance_input, body_gaps, formation_term, group_scale
from omniform.control.safety.guard import guard

# one robot's state row: virtual heading θ (rad); last DWA velocity (m/s, world) and ω (rad/s);
# progress along the DWA reference and along the goal polyline (m); time since the last decision
# (s); first-step flag; decisions stored in the memory ring; the last decision's outcome (admissible
# sample found, decided this step); counters; the last centroid estimate and heading target (m)
(
    THETA,
    V_X,
    V_Y,
    OMEGA,
    S_PATH,
    REF_S,
    SINCE,
    FIRST,
    FRAME,
    OK,
    DECIDED,
    DECISIONS,
    NO_ADMISSIBLE,
    CEN_X,
    CEN_Y,
    TARGET_X,
    TARGET_Y,
) = range(17)
STATE_SIZE = 17


def initial_state(rows: int | tuple[int, ...]) -> np.ndarray:
    """A zeroed state table (..., STATE_SIZE) with the first-step flag set."""
    shape = (rows,) if isinstance(rows, int) else tuple(rows)
    s = np.zeros((*shape, STATE_SIZE))
    s[..., FIRST] = 1.0
    s[..., OK] = 1.0
    return s


@njit(cache=True, nogil=True, error_model="numpy")
def centroid_estimate(
    i: int, odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, nbr_cnt: np.ndarray,
    desired_rel: np.ndarray, offsets: np.ndarray, n: float,
) -> tuple[float, float]:
    """ĉ_i = p_i + (1/N) Σ_j est(p_j − p_i): measured for seen neighbours, desired otherwise.

    Args:
        i: the robot's row of the tables; odom: (R, 2) own positions (m); rel: (R, K, 2) measured
            p_j − p_i; valid: (R, K) seen or not; nbr_cnt: (R,) neighbour slots in use;
            desired_rel: (R, K, 2) p*_j − p*_i; offsets: (R, 2) Σ_j (p*_j − p*_i) over all N
            robots (:func:`offset_sums`); n: N, the formation's size.
    """
    sx = offsets[i, 0]
    sy = offsets[i, 1]
    for k in range(nbr_cnt[i]):
        if valid[i, k]:
            sx += rel[i, k, 0] - desired_rel[i, k, 0]
            sy += rel[i, k, 1] - desired_rel[i, k, 1]
    return odom[i, 0] + sx / n, odom[i, 1] + sy / n


def offset_sums(desired: np.ndarray) -> np.ndarray:
    """(N, 2) Σ_j (p*_j − p*_i) for every robot i, summed over j in order (desired: (N, 2) p*)."""
    d = np.asarray(desired, dtype=np.float64)
    n = d.shape[0]
    out = np.zeros((n, 2))
    for i in range(n):
        sx = 0.0
        sy = 0.0
        for j in range(n):
            sx += float(d[j, 0]) - float(d[i, 0])
            sy += float(d[j, 1]) - float(d[i, 1])
        out[i, 0] = sx
        out[i, 1] = sy
    return out


@njit(cache=True, inline="always", error_model="numpy")
def neighbour_mean(
    i: int, v_nbr: np.ndarray, valid: np.ndarray, nbr_cnt: np.ndarray, own_x: float, own_y: float
) -> tuple[float, float]:
    """Mean of the DWA velocities ``v_nbr`` (K, 2) robot i received from the graph neighbours it
    sees (``valid`` (R, K)); its own last one (own_x, own_y) when it sees none."""
    sx = 0.0
    sy = 0.0
    k_n = 0
    for k in range(nbr_cnt[i]):
        if valid[i, k]:
            sx += v_nbr[k, 0]
            sy += v_nbr[k, 1]
            k_n += 1
    if k_n == 0:
        return own_x, own_y
    return sx / k_n, sy / k_n


@njit(cache=True, nogil=True, error_model="numpy")
def decide(
    i: int, cx: float, cy: float, odom: np.ndarray, valid: np.ndarray, away: np.ndarray,
    n_away: np.ndarray, v_nbr: np.ndarray, nbr_cnt: np.ndarray,
    ref: tuple[np.ndarray, np.ndarray, int, np.ndarray, int], goal_path: np.ndarray, goal_cum: np.ndarray,
    state: np.ndarray, new_state: np.ndarray,
    memory: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    work: tuple[np.ndarray, np.ndarray, np.ndarray], prm: np.ndarray, dwa: np.ndarray,
) -> None:
    """Robot i's DWA decision at centroid estimate (cx, cy): writes its new DWA velocity, ω, θ, path
    and goal progress, heading target and counters into row i of ``new_state``.

    Order as the robot knows things: the goal progress and the obstacle memory first (this
    decision's observation is in the costmap), the neighbours' DWA velocities of their last
    decision. Arguments as for :func:`robot_step`.
    """
    path, cum, count, stops, n_stops = ref
    mem_q, mem_normal, mem_shift, mem_count = memory
    field, occ, sq = work
    tol = prm[P.GOAL_TOL]
    if goal_cum.shape[0] >= 2:
        new_state[i, REF_S] = goal_progress(
            goal_path, goal_cum, cx, cy, state[i, REF_S], tol, prm[P.WAYPOINT_RADIUS]
        )
    frame = int(state[i, FRAME])
    remember(
        frame, odom[i, 0], odom[i, 1], away[i], n_away[i], mem_q[i], mem_normal[i], mem_shift[i],
        mem_count[i], dwa[D.PREDICTION], dwa[D.PERIOD], prm[P.MAX_SPEED],
    )
    new_state[i, FRAME] = frame + 1
    res = dwa[D.RESOLUTION]
    x0, y0 = observation_field(
        mem_q[i], mem_normal[i], mem_shift[i], mem_count[i], cx, cy, dwa[D.LINES] > 0.5, res, field[i],
        occ[i], sq[i],
    )
    reach = dwa[D.V_MAX] * dwa[D.HORIZON] * dwa[D.DT]
    s, k0, k1, end, tx, ty = locate(
        path, cum, count, stops, n_stops, cx, cy, state[i, S_PATH], dwa[D.LOOKAHEAD], reach, tol
    )
    mx, my = neighbour_mean(i, v_nbr, valid, nbr_cnt, state[i, V_X], state[i, V_Y])
    vx, vy, w, ok = choose(
        field[i], x0, y0, res, cx, cy, state[i, THETA], state[i, V_X], state[i, V_Y], state[i, OMEGA], mx, my,
        path, cum, k0, k1, end, tx, ty, dwa,
    )
    new_state[i, S_PATH] = s
    new_state[i, TARGET_X] = tx
    new_state[i, TARGET_Y] = ty
    new_state[i, V_X] = vx
    new_state[i, V_Y] = vy
    new_state[i, OMEGA] = w
    new_state[i, THETA] = state[i, THETA] + w * dwa[D.PERIOD]
    new_state[i, OK] = 1.0 if ok else 0.0
    new_state[i, DECIDED] = 1.0
    new_state[i, DECISIONS] = state[i, DECISIONS] + 1.0
    new_state[i, NO_ADMISSIBLE] = state[i, NO_ADMISSIBLE] + (0.0 if ok else 1.0)


@njit(cache=True, nogil=True, error_model="numpy")
def robot_step(
    i: int, odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, away: np.ndarray, n_away: np.ndarray,
    robots: np.ndarray, n_robots: np.ndarray, v_nbr: np.ndarray, nbr_w: np.ndarray, nbr_cnt: np.ndarray,
    desired_rel: np.ndarray, offsets: np.ndarray, c_f: np.ndarray,
    ref: tuple[np.ndarray, np.ndarray, int, np.ndarray, int], goal_path: np.ndarray, goal_cum: np.ndarray,
    state: np.ndarray, new_state: np.ndarray,
    memory: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    work: tuple[np.ndarray, np.ndarray, np.ndarray], wbuf: np.ndarray, scratch: np.ndarray, dt: float,
    prm: np.ndarray, dwa: np.ndarray, safety: tuple[Any, ...],
) -> tuple[float, float]:
    """Robot i's command u_i = u_i^f + u_push + s·u_i^dwa (eq. 3.14) from its local observation,
    through the safety filter (``control.safety.guard``; unchanged with the filter off), and its
    next state row.

    Every array but the reference, the goal polyline and the work buffers is a table over the
    robots of one episode; the step reads robot i's rows only and writes robot i's row of
    ``new_state`` (and its rows of ``memory`` and ``work``).

    Args:
        i: the robot.
        odom: (R, 2) own positions (odometry, m).
        rel: (R, K, 2) measured p_j − p_i of the neighbour slots; valid: (R, K) bool, seen or not
            (an unseen neighbour gets formation weight 0 and its desired offset in ĉ_i).
        away: (R, M, 2) p_i − q for the obstacle points q the robot senses; n_away: (R,) valid rows.
        robots: (R, R', 2) p_i − p_j for the other robots it senses (centres); n_robots: (R,).
        v_nbr: (K, 2) the DWA velocities robot i's neighbours broadcast after their last decision.
        nbr_w: (R, K) edge weights w_ij; nbr_cnt: (R,) neighbour slots in use.
        desired_rel: (R, K, 2) desired p*_j − p*_i; offsets: (R, 2) Σ_j (p*_j − p*_i).
        c_f: (R,) effective formation gains (1/s, ``control.gains``).
        ref: robot i's DWA reference (path (P, 2), arc lengths (P,), vertices, stop arc lengths (Q,),
            stops) — the planner's path or the straight lines through the goal points.
        goal_path, goal_cum: (W, 2) the scenario's goal polyline and its arc lengths (for ``ref_s``).
        state, new_state: (R, STATE_SIZE) state tables (read row i, write row i).
        memory: the obstacle memory rings (q (R, F, M', 2), normal (R, F, M', 2), shift (R, F, M'),
            count (R, F); :class:`~omniform.control.dwa.memory.ObstacleMemory`), M' ≥ n_away[i].
        work: the costmap (field, occ, sq), each (R, H, H) (``costmap.costmap_cells``).
        wbuf: (K,) work space; scratch: (max(R', 1), 2) work space.
        dt: time since the previous step (s).
        prm: the reactive law's parameter vector (``control.params``: radius, robot push,
            actuator speed, goal tolerance); dwa: the DWA's (``control.dwa.params``).
        safety: robot i's episode's safety filter tables (``control.safety.guard``).

    Returns:
        (u_x, u_y) in m/s, world axes.
    """
    for a in range(STATE_SIZE):
        new_state[i, a] = state[i, a]
    cx, cy = centroid_estimate(i, odom, rel, valid, nbr_cnt, desired_rel, offsets, dwa[D.N_ROBOTS])
    new_state[i, CEN_X] = cx
    new_state[i, CEN_Y] = cy
    cnt = nbr_cnt[i]
    for k in range(cnt):
        wbuf[k] = nbr_w[i, k] if valid[i, k] else 0.0
    ufx, ufy = formation_term(rel[i], desired_rel[i], wbuf, cnt, c_f[i])
    urx = 0.0
    ury = 0.0
    safe = prm[P.ROBOT_SAFE]
    if safe > 0.0:
        m = body_gaps(robots[i], n_robots[i], 2.0 * prm[P.RADIUS], safe, scratch)
        urx, ury = avoidance_input(scratch, m, safe, prm[P.C_ALPHA], True, 0.0, 0.0, 0.0)
    new_state[i, DECIDED] = 0.0
    if state[i, FIRST] > 0.5 or state[i, SINCE] + 0.5 * dt >= dwa[D.PERIOD]:
        decide(
            i, cx, cy, odom, valid, away, n_away, v_nbr, nbr_cnt, ref, goal_path, goal_cum, state, new_state,
            memory, work, prm, dwa,
        )
        new_state[i, SINCE] = 0.0
    new_state[i, SINCE] += dt
    new_state[i, FIRST] = 0.0
    ufx += urx
    ufy += ury
    vx = new_state[i, V_X]
    vy = new_state[i, V_Y]
    sc = group_scale(ufx, ufy, vx, vy, prm[P.MAX_SPEED])
    return guard(
        i, ufx + sc * vx, ufy + sc * vy, odom, away, n_away, robots, n_robots, safety,
        (rel, valid, desired_rel, nbr_cnt, 1.0, 0.0),
    )
