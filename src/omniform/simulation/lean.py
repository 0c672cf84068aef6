"""The fused kernel's lean path: the common Monte-Carlo case, stepped without the general tables.

Most batch runs use none of the fused kernel's optional machinery — no ``comms`` (every message
arrives, no robot fails), no safety filter, no payload — and a team small enough for the
all-pairs lists (``simulation.near.ALL_PAIRS_UP_TO``); the planner may take over
(``planning.takeover``, as in the general kernel). For those (:func:`eligible`)
the engine calls :func:`lean_batch` instead of ``simulation.kernel.simulate_batch``. It steps the
same law and scores the same metrics, in the same order of floating-point operations, so its
results are the general kernel's bit for bit (the tests run both on several worlds); what it
leaves out is the work that machinery costs even when it is off:

* the ideal observation is not copied into the law's tables (relative neighbour positions,
  obstacle and teammate vectors, the neighbours' ζ): each robot's step reads it where it is —
  the positions, the closest obstacle points and the pair distances — through the law's own
  per-row terms (``control.reactive.terms``: :func:`body_gap`, :func:`point_push`, ...);
* the pair lists, the link, team, safety and payload tables are not made, and the step carries no
  switch for them.

Every robot still computes its command from its own local observation (SPEC §1): the step for
robot i reads robot i's position, its graph neighbours' relative positions and broadcast ζ (and
centroid estimates in ``consensus`` mode), the obstacle points and teammates within its reach,
and, with the thesis' coordinator, the coordinator's centroid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.reactive.terms import (
    body_gap,
    centroid_estimate,
    combine_command,
    point_push,
    zeta_rate_of,
)
from omniform.control.reference import path_point, path_shape, shaped
from omniform.control.safety import params as SP  # noqa: N812
from omniform.core.jit import njit_borrowed
from omniform.models.actuator import actuate
from omniform.planning import takeover as TK  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.near import ALL_PAIRS_UP_TO, observe_obstacles

#: the engine takes the lean path for the runs it serves (off: the general kernel for every run,
#: as the tests do to compare the two)
ENABLED = True


def eligible(c: Any) -> bool:
    """Whether the compiled scenario ``c`` (``simulation.compile.Compiled``) runs on the lean path:
    no comms, no robot failure, safety filter off, no payload, and at most ``ALL_PAIRS_UP_TO``
    robots (the planner may take over)."""
    return bool(
        not c.links.enabled
        and np.all(c.links.fail_step > c.n_steps)
        and c.safety[SP.ENABLED] < 0.5
        and c.payload is None
        and c.desired.shape[0] <= ALL_PAIRS_UP_TO
    )


@njit(cache=True, inline="always", error_model="numpy")
def _pairs(p: np.ndarray, prm: np.ndarray, pair: np.ndarray, sc: np.ndarray, collided: bool) -> bool:
    """The least separation into ``sc``, whether two bodies overlap (or ``collided`` already),
    and into ``pair`` (N, N) the centre distances of the pairs a teammate push may use (inf for the
    others): the all-pairs lists' (``simulation.near``) and ``scoring._contacts``' values. The least
    separation is the root of the least squared distance (the root is monotonic and correctly
    rounded: the same number); a pair's root is taken only where its square is within a hair of
    the push's reach or of a contact."""
    n = p.shape[0]
    radius = prm[P.RADIUS]
    reach = 2.0 * radius + max(prm[P.ROBOT_SAFE], 0.0)
    near2 = (reach * (1.0 + 1e-9)) ** 2
    least = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            d2 = (p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2
            least = min(least, d2)
            d = math.inf
            if d2 <= near2:
                d = math.sqrt(d2)
                if radius > 0.0 and d < 2.0 * radius:
                    collided = True
            pair[i, j] = d
            pair[j, i] = d
    if n > 1:
        sc[S.M_MIN_SEPARATION] = min(sc[S.M_MIN_SEPARATION], math.sqrt(least))
    return collided


@njit(cache=True, inline="always", error_model="numpy")
def _pushes(
    i: int, p: np.ndarray, n_obs: int, cp: np.ndarray, pair: np.ndarray, ex: float, ey: float, prm: np.ndarray
) -> tuple[float, float, float, float]:
    """Robot i's obstacle push u_α (eq. 3.7) and teammate push from its ideal observation: the
    ``n_obs`` obstacles' closest points ``cp`` (N, K, 3) and the centre distances ``pair`` (N, N) within its
    reach, ascending, as ``kernel._observe`` lists them for the law's ``_command``."""
    radius = prm[P.RADIUS]
    r_safe = prm[P.R_SAFE]
    tangential = prm[P.TANGENTIAL]
    gn = math.sqrt(ex * ex + ey * ey) if tangential > 0.0 else 0.0
    cont = prm[P.ALPHA_CONTINUOUS] > 0.5
    ax = 0.0
    ay = 0.0
    for k in range(n_obs):
        if cp[i, k, 2] - radius <= r_safe:
            kept, sx, sy = body_gap(p[i, 0] - cp[i, k, 0], p[i, 1] - cp[i, k, 1], radius, r_safe)
            if kept:
                ax, ay = point_push(ax, ay, sx, sy, r_safe, cont, tangential, gn, -ex, -ey)
    r_robot = prm[P.ROBOT_SAFE]
    bx = 0.0
    by = 0.0
    if r_robot > 0.0:
        for j in range(p.shape[0]):
            if j != i and pair[i, j] - 2.0 * radius <= r_robot:
                kept, sx, sy = body_gap(p[i, 0] - p[j, 0], p[i, 1] - p[j, 1], 2.0 * radius, r_robot)
                if kept:
                    bx, by = point_push(bx, by, sx, sy, r_robot, True, 0.0, 0.0, 0.0, 0.0)
    c_alpha = prm[P.C_ALPHA]
    return c_alpha * ax, c_alpha * ay, c_alpha * bx, c_alpha * by


@njit(cache=True, inline="always", error_model="numpy")
def _robot(
    i: int, p: np.ndarray, kinds: np.ndarray, cp: np.ndarray, pair: np.ndarray, cx: float, cy: float,
    est: np.ndarray, enb: np.ndarray, nbr: np.ndarray, nbr_w: np.ndarray, nbr_cnt: np.ndarray,
    desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray, ref_cum: np.ndarray, c_f: np.ndarray,
    prm: np.ndarray, state: np.ndarray, new_state: np.ndarray,
) -> tuple[float, float]:
    """Robot i's command u_i (eq. 3.2) and its next state row, as ``reactive.step.robot_step``
    computes them from ideal sensing with the safety filter off (every neighbour seen)."""
    mode = int(prm[P.CENTROID])
    s_i = state[i, R.REF_S]
    a, b = path_shape(ref_path, ref_cum, s_i)
    dx, dy = shaped(a, b, dofs[i, 0], dofs[i, 1])
    est_x, est_y = centroid_estimate(mode, p[i, 0], p[i, 1], dx, dy, state[i, R.Q_X], state[i, R.Q_Y], cx, cy)
    rx, ry = path_point(ref_path, ref_cum, s_i)
    ex = est_x - rx
    ey = est_y - ry
    zx = state[i, R.ZETA_X]
    zy = state[i, R.ZETA_Y]
    ufx = 0.0
    ufy = 0.0
    zsx = 0.0
    zsy = 0.0
    for k in range(nbr_cnt[i]):
        j = nbr[i, k]
        wk = nbr_w[i, k]
        ddx, ddy = shaped(a, b, desired_rel[i, k, 0], desired_rel[i, k, 1])
        ufx += wk * ((p[j, 0] - p[i, 0]) - ddx)
        ufy += wk * ((p[j, 1] - p[i, 1]) - ddy)
        zsx += wk * (state[j, R.ZETA_X] - zx)
        zsy += wk * (state[j, R.ZETA_Y] - zy)
        if mode == 2:
            enb[k, 0] = est[j, 0]
            enb[k, 1] = est[j, 1]
    ufx *= c_f[i]
    ufy *= c_f[i]
    uax, uay, urx, ury = _pushes(i, p, kinds.shape[0], cp, pair, ex, ey, prm)
    dzx = 0.0
    dzy = 0.0
    if prm[P.T_DIFFUSION] > 0.5:
        dzx, dzy = zeta_rate_of(zsx, zsy, zx, zy, prm[P.C_ZETA], uax, uay, prm[P.ZETA_LEAK])
    ux, uy = combine_command(
        ufx, ufy, uax, uay, urx, ury, zx, zy, ex, ey, state[i, R.GAMMA_X], state[i, R.GAMMA_Y],
        state[i, R.RHO_X], state[i, R.RHO_Y], prm,
    )
    R.next_state(i, state, new_state, dzx, dzy, ex, ey, est_x, est_y, enb, nbr_w, nbr_cnt, ref_cum, prm)
    return ux, uy


@njit(cache=True, inline="always", error_model="numpy")
def _scored(
    step: int, p: np.ndarray, p_old: np.ndarray, cp: np.ndarray, pair: np.ndarray, cx: float, cy: float,
    ref_min: float, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray, seg_range: np.ndarray,
    off: np.ndarray, nbr: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray, dstar0: np.ndarray,
    survivors: tuple[Any, ...], ref_path: np.ndarray, ref_cum: np.ndarray, goal_path: np.ndarray,
    prm: np.ndarray, sc: np.ndarray, dist_err: np.ndarray,
) -> bool:
    """The step's ideal observation (closest points into ``cp``, pair distances into ``pair``) and
    its score (``scoring.score_step``'s, with the centroid (cx, cy)); True while the episode goes on."""
    observe_obstacles(p, kinds, circles, segs, seg_range, off, cp)
    radius = prm[P.RADIUS]
    min_clear, collided = S.obstacle_contacts(step, p, p_old, cp, kinds, segs, seg_range, off, radius, sc)
    sc[S.M_MIN_CLEARANCE] = min_clear
    collided = _pairs(p, prm, pair, sc, collided)
    return S.judge_step(
        step, cx, cy, collided, p, cp, kinds, circles, segs, seg_range, off, nbr, nbr_cnt, desired_rel,
        dstar0, survivors, ref_min, ref_path, ref_cum, goal_path, prm, sc, dist_err,
    )


@njit_borrowed()
def _episode(
    work: tuple[Any, ...], dofs: np.ndarray, dstar0: np.ndarray, desired_rel: np.ndarray, nbr: np.ndarray,
    nbr_w: np.ndarray, nbr_cnt: np.ndarray, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray,
    seg_range: np.ndarray, offsets: np.ndarray, ref_path: np.ndarray, ref_cum: np.ndarray,
    goal_path: np.ndarray, survivors: tuple[Any, ...], prm: np.ndarray, c_f: np.ndarray, n_steps: int,
    log_every: int, sc: np.ndarray, path_len: np.ndarray, dist_err: np.ndarray, log: np.ndarray,
    log_zeta: np.ndarray, log_ref: np.ndarray, logging: bool, start: int, take_after: float, since: float,
) -> int:
    """One episode on the work arrays of :func:`lean_batch`, its score and (``logging``) its log
    written; returns −1 at its end, or the step at which the planner takes over (``start``,
    ``take_after``, ``since``: as ``kernel._episode_loop``'s). Other arguments as
    ``kernel.simulate_batch``'s for one episode."""
    p, p_old, v, u, state, new_state, cp, pair, est, enb = work
    n = p.shape[0]
    dt = prm[P.DT]
    mode = int(prm[P.CENTROID])
    act_on = prm[P.ACT_ENABLED] > 0.5
    if start == 0:
        S.score_init(sc)
    for step in range(start, n_steps + 1):
        ref_min = state[0, R.REF_S]
        for i in range(1, n):
            ref_min = min(ref_min, state[i, R.REF_S])
        cx = 0.0
        cy = 0.0
        for i in range(n):
            cx += p[i, 0] / n
            cy += p[i, 1] / n
        if start == 0 or step > start:  # the step a takeover returned at was observed and scored then
            if not _scored(
                step, p, p_old, cp, pair, cx, cy, ref_min, kinds, circles, segs, seg_range, offsets[step],
                nbr, nbr_cnt, desired_rel, dstar0, survivors, ref_path, ref_cum, goal_path, prm, sc, dist_err,
            ):
                break
            if step == n_steps:
                break
            if take_after < math.inf and step * dt - max(sc[S.S_BEST_T], since) > take_after:
                return _hand_back(step, state, work)
        if mode == 2:
            for i in range(n):
                est[i, 0], est[i, 1] = R.estimate(
                    i, state, p[i, 0], p[i, 1], dofs[i], cx, cy, mode, ref_path, ref_cum
                )
        for i in range(n):
            u[i, 0], u[i, 1] = _robot(
                i, p, kinds, cp, pair, cx, cy, est, enb, nbr, nbr_w, nbr_cnt, desired_rel, dofs, ref_path,
                ref_cum, c_f, prm, state, new_state,
            )
            v[i, 0], v[i, 1] = actuate(
                u[i, 0], u[i, 1], v[i, 0], v[i, 1], dt, act_on, prm[P.DEADZONE], prm[P.MIN_SPEED],
                prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
            )
        if logging and step % log_every == 0:
            _log_row(step // log_every, p, u, v, state, ref_path, ref_cum, ref_min, log, log_zeta, log_ref)
        for i in range(n):
            p_old[i, 0] = p[i, 0]
            p_old[i, 1] = p[i, 1]
            p[i, 0] += v[i, 0] * dt
            p[i, 1] += v[i, 1] * dt
            path_len[i] += math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2) * dt
        state, new_state = new_state, state
    S.score_finish(sc, p, prm)
    return -1


@njit(cache=True, inline="always", error_model="numpy")
def _hand_back(step: int, state: np.ndarray, work: tuple[Any, ...]) -> int:
    """``step``, with the current state table copied into the work tuple's own (``work[4]``) at an
    odd step, element by element, as ``kernel._hand_back`` does: where :func:`_episode` goes on
    from after a takeover (the planner restarts that table)."""
    if step % 2 == 1:
        for i in range(state.shape[0]):
            for a in range(state.shape[1]):
                work[4][i, a] = state[i, a]
    return step


@njit(cache=True, inline="always", error_model="numpy")
def _log_row(
    row: int, p: np.ndarray, u: np.ndarray, v: np.ndarray, state: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, ref_min: float, log: np.ndarray, log_zeta: np.ndarray, log_ref: np.ndarray,
) -> None:
    """Log row ``row`` as the general kernel writes it: the positions, applied velocities and
    commands of the step, the ζ its control acted on and the reference point."""
    for i in range(p.shape[0]):
        for a in range(2):
            log[row, i, a] = p[i, a]
            log[row, i, 2 + a] = v[i, a]
            log[row, i, 4 + a] = u[i, a]
            log_zeta[row, i, a] = state[i, R.ZETA_X + a]
    log_ref[row, 0], log_ref[row, 1] = path_point(ref_path, ref_cum, ref_min)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def lean_batch(
    p0: np.ndarray, dofs: np.ndarray, dstar0: np.ndarray, desired_rel: np.ndarray, nbr: np.ndarray,
    nbr_w: np.ndarray, nbr_cnt: np.ndarray, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray,
    seg_range: np.ndarray, offsets: np.ndarray, ref_path: np.ndarray, ref_cum: np.ndarray,
    goal_path: np.ndarray, survivors: tuple[Any, ...], prm: np.ndarray, c_f: np.ndarray, n_steps: int,
    log_every: int, log_slot: np.ndarray, sc: np.ndarray, path_len: np.ndarray, dist_err: np.ndarray,
    log: np.ndarray, log_zeta: np.ndarray, log_ref: np.ndarray, takeover: tuple[Any, ...], taken: np.ndarray,
) -> None:
    """Every episode of a batch on the lean path, in parallel (arguments and outputs as
    ``kernel.simulate_batch``'s; ``survivors``: (fail_step, score_from, dofs) as
    ``scoring.score_step`` takes them; ``takeover``, ``taken``: the planner's tables and the
    episodes' takeover records, as there)."""
    n = p0.shape[1]
    n_obs = max(kinds.shape[0], 1)
    kmax = max(nbr.shape[1], 1)
    for b in prange(p0.shape[0]):
        slot = log_slot[b]
        s = max(slot, 0)
        state = np.zeros((n, R.STATE_SIZE))
        for i in range(n):
            state[i, R.FIRST] = 1.0
        work = (
            p0[b].copy(), p0[b].copy(), np.zeros((n, 2)), np.zeros((n, 2)), state,
            np.zeros((n, R.STATE_SIZE)), np.zeros((n, n_obs, 3)), np.zeros((n, n)), np.zeros((n, 2)),
            np.zeros((kmax, 2)),
        )
        take = prm[P.TAKEOVER]
        rp, rc = ref_path, ref_cum
        k = 0
        since = -math.inf
        while k >= 0:
            k = _episode(
                work, dofs, dstar0, desired_rel, nbr, nbr_w, nbr_cnt, kinds, circles, segs, seg_range,
                offsets, rp, rc, goal_path, survivors, prm, c_f, n_steps, log_every, sc[b], path_len[b],
                dist_err[b], log[s], log_zeta[s], log_ref[s], slot >= 0, k, take, since,
            )
            if k < 0:
                break
            # the planner takes over (planning.takeover): a path from the centroid as it is now
            rp, rc, take, since = TK.take_over(
                takeover, k, work[0], work[4], survivors, sc[b], goal_path, prm, kinds, circles, segs,
                seg_range, offsets[k], taken[b], rp, rc, take,
            )
