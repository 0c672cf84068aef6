"""The fused batch kernel: every episode of a batch stepped with ideal sensing in compiled code.

Episodes are independent, so the kernel runs them in parallel (``prange``) and each one steps
until it finishes (done masks are per episode: a finished episode costs nothing more). Within an
episode every step does, in order: observe (closest obstacle points, neighbour relative positions)
→ score (:mod:`omniform.simulation.scoring`) → control each robot from its local observation with
:func:`omniform.control.reactive.reactive_command` → actuator model → integrate (explicit Euler).
The stepped engine (:mod:`omniform.simulation.stepper`) runs the same functions with other sensing,
controllers and plants.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import (
    advance_state,
    avoidance_input,
    body_gaps,
    centroid_estimate,
    combine_command,
    consensus_gradient,
    formation_term,
    zeta_rate,
)
from omniform.control.reference import advance_reference, path_point
from omniform.models.actuator import actuate
from omniform.simulation.scoring import observe_world, score_finish, score_init, score_step

LOG_FIELDS = 6  # px, py, vx, vy, ux, uy per robot; zeta logged separately


@njit(cache=True, error_model="numpy")
def simulate_episode(
    p0: np.ndarray,
    desired: np.ndarray,
    desired_rel: np.ndarray,
    nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    offsets: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    goal_path: np.ndarray,
    prm: np.ndarray,
    n_steps: int,
    log_every: int,
    sc: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
    logging: bool,
) -> None:
    """Run one episode to its end, writing its score and (optionally) a log.

    Args:
        p0: (N, 2) start positions.
        desired: (N, 2) desired positions p*_i.
        desired_rel: (N, Kmax, 2) p*_j − p*_i for each neighbour slot.
        nbr, nbr_w, nbr_cnt: neighbour table (see ``formation.graph.neighbour_table``).
        kinds, circles, segs, seg_range: the world (see ``world.world.World``).
        offsets: (n_steps + 1, K, 2) obstacle displacement at each step.
        ref_path, ref_cum: (W, 2) centroid reference path and its cumulative arc lengths.
        goal_path: (W', 2) the goal's waypoints for the scorer, (0, 2) for a point goal.
        prm: parameter vector (``control.params``).
        sc: (score_size(W'),) output (``simulation.scoring``); path_len: (N,) output; dist_err: (N, 2)
            output sums of the |‖p_j − p_0‖ − ‖p*_j − p*_0‖| error and its square (row 0 unused).
        log: (T, N, 6), log_zeta: (T, N, 2), log_ref: (T, 2) outputs when ``logging``.
    """
    n = p0.shape[0]
    kmax = nbr.shape[1]
    n_obs = kinds.shape[0]
    dt = prm[P.DT]
    radius = prm[P.RADIUS]
    r_safe = prm[P.R_SAFE]
    r_robot = prm[P.ROBOT_SAFE]
    mode = int(prm[P.CENTROID])
    k_cons = prm[P.K_CONSENSUS]
    act_on = prm[P.ACT_ENABLED] > 0.5
    diffusion = prm[P.T_DIFFUSION] > 0.5
    path_total = ref_cum[ref_cum.shape[0] - 1]

    p = p0.copy()
    p_old = p0.copy()
    v = np.zeros((n, 2))
    u = np.zeros((n, 2))
    zeta = np.zeros((n, 2))
    dzeta = np.zeros((n, 2))
    gamma = np.zeros((n, 2))
    rho = np.zeros((n, 2))
    e = np.zeros((n, 2))
    e_prev = np.zeros((n, 2))
    q = np.zeros((n, 2))
    dq = np.zeros((n, 2))
    est = np.zeros((n, 2))
    ref_s = np.zeros(n)
    rel = np.zeros((kmax, 2))
    znb = np.zeros((kmax, 2))
    away = np.zeros((max(n_obs, 1), 2))
    robots = np.zeros((max(n, 1), 2))
    scratch = np.zeros((max(n_obs, n, 1), 2))
    cp = np.zeros((n, max(n_obs, 1), 3))
    pair = np.zeros((n, n))
    dstar0 = np.zeros(n)
    for j in range(1, n):
        dstar0[j] = math.sqrt((desired[j, 0] - desired[0, 0]) ** 2 + (desired[j, 1] - desired[0, 1]) ** 2)
    dofs = np.zeros((n, 2))
    for i in range(n):
        for j in range(n):
            dofs[i, 0] += desired[j, 0] / n
            dofs[i, 1] += desired[j, 1] / n
        dofs[i, 0] -= desired[i, 0]
        dofs[i, 1] -= desired[i, 1]
    n_edges = 0
    for i in range(n):
        for k in range(nbr_cnt[i]):
            if nbr[i, k] > i:
                n_edges += 1

    score_init(sc)
    for step in range(n_steps + 1):
        observe_world(p, kinds, circles, segs, seg_range, offsets[step], cp, pair)
        ref_min = ref_s[0]
        for i in range(1, n):
            ref_min = min(ref_min, ref_s[i])
        if not score_step(
            step, p, p_old, cp, pair, kinds, segs, seg_range, offsets[step], nbr, nbr_cnt, desired_rel,
            dstar0, n_edges, ref_min, ref_path, ref_cum, goal_path, prm, sc, dist_err,
        ):
            break
        if step == n_steps:
            break
        cx = 0.0
        cy = 0.0
        if mode == 0:
            for i in range(n):
                cx += p[i, 0] / n
                cy += p[i, 1] / n
        for i in range(n):
            est[i, 0], est[i, 1] = centroid_estimate(
                mode, p[i, 0], p[i, 1], dofs[i, 0], dofs[i, 1], q[i, 0], q[i, 1], cx, cy
            )
        # --- control, robot by robot, from local information
        for i in range(n):
            cnt = nbr_cnt[i]
            for k in range(cnt):
                j = nbr[i, k]
                rel[k, 0] = p[j, 0] - p[i, 0]
                rel[k, 1] = p[j, 1] - p[i, 1]
                znb[k, 0] = zeta[j, 0]
                znb[k, 1] = zeta[j, 1]
            rx, ry = path_point(ref_path, ref_cum, ref_s[i])
            e[i, 0] = est[i, 0] - rx
            e[i, 1] = est[i, 1] - ry
            ufx, ufy = formation_term(rel, desired_rel[i], nbr_w[i], cnt, prm[P.C_F])
            m = 0
            for k in range(n_obs):
                if cp[i, k, 2] - radius <= r_safe:
                    away[m, 0] = p[i, 0] - cp[i, k, 0]
                    away[m, 1] = p[i, 1] - cp[i, k, 1]
                    m += 1
            m = body_gaps(away, m, radius, r_safe, scratch)
            uax, uay = avoidance_input(
                scratch, m, r_safe, prm[P.C_ALPHA], prm[P.ALPHA_CONTINUOUS] > 0.5, prm[P.TANGENTIAL],
                -e[i, 0], -e[i, 1],
            )
            urx = 0.0
            ury = 0.0
            if r_robot > 0.0:
                mr = 0
                for j in range(n):
                    if j != i and pair[i, j] - 2.0 * radius <= r_robot:
                        robots[mr, 0] = p[i, 0] - p[j, 0]
                        robots[mr, 1] = p[i, 1] - p[j, 1]
                        mr += 1
                mr = body_gaps(robots, mr, 2.0 * radius, r_robot, scratch)
                urx, ury = avoidance_input(scratch, mr, r_robot, prm[P.C_ALPHA], True, 0.0, 0.0, 0.0)
            if diffusion:
                dzeta[i, 0], dzeta[i, 1] = zeta_rate(
                    zeta[i, 0], zeta[i, 1], znb, nbr_w[i], cnt, prm[P.C_ZETA], uax, uay, prm[P.ZETA_LEAK]
                )
            u[i, 0], u[i, 1] = combine_command(
                ufx, ufy, uax, uay, urx, ury, zeta[i, 0], zeta[i, 1], e[i, 0], e[i, 1], gamma[i, 0],
                gamma[i, 1], rho[i, 0], rho[i, 1], prm,
            )
        # --- log the state this control acted on
        if logging and step % log_every == 0:
            row = step // log_every
            for i in range(n):
                log[row, i, 0] = p[i, 0]
                log[row, i, 1] = p[i, 1]
                log[row, i, 4] = u[i, 0]
                log[row, i, 5] = u[i, 1]
                log_zeta[row, i, 0] = zeta[i, 0]
                log_zeta[row, i, 1] = zeta[i, 1]
            log_ref[row, 0], log_ref[row, 1] = path_point(ref_path, ref_cum, ref_min)
        # --- actuator and integration
        for i in range(n):
            v[i, 0], v[i, 1] = actuate(
                u[i, 0], u[i, 1], v[i, 0], v[i, 1], dt, act_on, prm[P.DEADZONE], prm[P.MIN_SPEED],
                prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
            )
            if logging and step % log_every == 0:
                log[step // log_every, i, 2] = v[i, 0]
                log[step // log_every, i, 3] = v[i, 1]
        for i in range(n):
            p_old[i, 0] = p[i, 0]
            p_old[i, 1] = p[i, 1]
            p[i, 0] += v[i, 0] * dt
            p[i, 1] += v[i, 1] * dt
            path_len[i] += math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2) * dt
            zeta[i, 0], zeta[i, 1], gamma[i, 0], gamma[i, 1], rho[i, 0], rho[i, 1] = advance_state(
                zeta[i, 0], zeta[i, 1], dzeta[i, 0], dzeta[i, 1], gamma[i, 0], gamma[i, 1], rho[i, 0],
                rho[i, 1], e_prev[i, 0], e_prev[i, 1], e[i, 0], e[i, 1], step == 0, prm,
            )
            e_prev[i, 0] = e[i, 0]
            e_prev[i, 1] = e[i, 1]
            ref_s[i] = advance_reference(ref_s[i], e[i, 0], e[i, 1], path_total, prm)
        if mode == 2:
            # q' = −k Σ_j w_ij (x_i − x_j) with the neighbours' broadcast estimates x_j
            for i in range(n):
                dq[i, 0], dq[i, 1] = consensus_gradient(i, est, nbr, nbr_w, nbr_cnt)
            for i in range(n):
                q[i, 0] -= k_cons * dq[i, 0] * dt
                q[i, 1] -= k_cons * dq[i, 1] * dt
    score_finish(sc, p, prm)


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch(
    p0: np.ndarray,
    desired: np.ndarray,
    desired_rel: np.ndarray,
    nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    offsets: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    goal_path: np.ndarray,
    prm: np.ndarray,
    n_steps: int,
    log_every: int,
    log_slot: np.ndarray,
    sc: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
) -> None:
    """All episodes of a batch; p0 is (B, N, 2), outputs (B, ...) with sc (B, score_size(W')), logs
    (L, T, ...).

    ``log_slot[b]`` is the log row of episode b, or −1 for an unlogged episode.
    """
    for b in prange(p0.shape[0]):
        slot = log_slot[b]
        s = max(slot, 0)
        simulate_episode(
            p0[b],
            desired,
            desired_rel,
            nbr,
            nbr_w,
            nbr_cnt,
            kinds,
            circles,
            segs,
            seg_range,
            offsets,
            ref_path,
            ref_cum,
            goal_path,
            prm,
            n_steps,
            log_every,
            sc[b],
            path_len[b],
            dist_err[b],
            log[s],
            log_zeta[s],
            log_ref[s],
            slot >= 0,
        )
