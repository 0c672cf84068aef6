"""The fused batch kernel: every episode of a batch stepped with ideal sensing in compiled code.

Episodes are independent, so the kernel runs them in parallel (``prange``) and each one steps
until it finishes (done masks are per episode: a finished episode costs nothing more). Within an
episode every step does, in order: observe (closest obstacle points, neighbour relative positions)
→ score (:mod:`omniform.simulation.scoring`) → control each robot from its local observation with
the reactive law's one per-robot step (:func:`omniform.control.reactive.step.robot_step`, inlined)
→ actuator model → integrate (explicit Euler). The stepped engine (:mod:`omniform.simulation.stepper`)
calls the same step through the law's batch part with other sensing and plants.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.reference import path_point
from omniform.core.jit import njit_borrowed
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
    c_f: np.ndarray,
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
        prm: parameter vector (``control.params``); c_f: (N,) each robot's effective formation gain
            (``control.gains``).
        sc: (score_size(W'),) output (``simulation.scoring``); path_len: (N,) output; dist_err: (N, 2)
            output sums of the |‖p_j − p_0‖ − ‖p*_j − p*_0‖| error and its square (row 0 unused).
        log: (T, N, 6), log_zeta: (T, N, 2), log_ref: (T, 2) outputs when ``logging``.
    """
    n = p0.shape[0]
    kmax = nbr.shape[1]
    n_obs = kinds.shape[0]

    p = p0.copy()
    p_old = p0.copy()
    v = np.zeros((n, 2))
    u = np.zeros((n, 2))
    state = np.zeros((n, R.STATE_SIZE))
    new_state = np.zeros((n, R.STATE_SIZE))
    for i in range(n):
        state[i, R.FIRST] = 1.0
    est = np.zeros((n, 2))
    rel = np.zeros((n, kmax, 2))
    znb = np.zeros((kmax, 2))
    enb = np.zeros((kmax, 2))
    valid = np.ones((n, kmax), dtype=np.bool_)
    wbuf = np.zeros(kmax)
    away = np.zeros((n, max(n_obs, 1), 2))
    n_away = np.zeros(n, dtype=np.int64)
    robots = np.zeros((n, max(n, 1), 2))
    n_robots = np.zeros(n, dtype=np.int64)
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

    work = (
        p, p_old, v, u, state, new_state, est, rel, znb, enb, valid, wbuf, away, n_away, robots, n_robots,
        scratch, cp, pair, dstar0, dofs,
    )
    _episode_loop(
        work, n_edges, desired_rel, nbr, nbr_w, nbr_cnt, kinds, circles, segs, seg_range, offsets, ref_path,
        ref_cum, goal_path, prm, c_f, n_steps, log_every, sc, path_len, dist_err, log, log_zeta, log_ref,
        logging,
    )


@njit_borrowed()
def _episode_loop(
    work: tuple[np.ndarray, ...],
    n_edges: int,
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
    c_f: np.ndarray,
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
    """The steps of one episode on the work arrays of :func:`simulate_episode`.

    Compiled without numba's reference counting (it allocates nothing): in a loop this hot the
    atomic reference-count updates of every array handed to a function or sliced cost as much as
    the arithmetic (BENCHMARKS.md, "the per-robot step and reference counting").
    """
    (
        p, p_old, v, u, state, new_state, est, rel, znb, enb, valid, wbuf, away, n_away, robots, n_robots,
        scratch, cp, pair, dstar0, dofs,
    ) = work
    n = p.shape[0]
    n_obs = kinds.shape[0]
    dt = prm[P.DT]
    radius = prm[P.RADIUS]
    r_safe = prm[P.R_SAFE]
    r_robot = prm[P.ROBOT_SAFE]
    mode = int(prm[P.CENTROID])
    act_on = prm[P.ACT_ENABLED] > 0.5
    score_init(sc)
    for step in range(n_steps + 1):
        observe_world(p, kinds, circles, segs, seg_range, offsets[step], cp, pair)
        ref_min = state[0, R.REF_S]
        for i in range(1, n):
            ref_min = min(ref_min, state[i, R.REF_S])
        if not score_step(
            step, p, p_old, cp, pair, kinds, circles, segs, seg_range, offsets[step], nbr, nbr_cnt,
            desired_rel, dstar0, n_edges, ref_min, ref_path, ref_cum, goal_path, prm, sc, dist_err,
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
        if mode == 2:
            for i in range(n):
                est[i, 0], est[i, 1] = R.estimate(i, state, p[i, 0], p[i, 1], dofs[i], cx, cy, mode)
        # --- observe: every robot's local observation (only the obstacles and robots within reach
        # of the avoidance law; the step's own filter gives the same rows, this one is cheaper)
        for i in range(n):
            for k in range(nbr_cnt[i]):
                j = nbr[i, k]
                rel[i, k, 0] = p[j, 0] - p[i, 0]
                rel[i, k, 1] = p[j, 1] - p[i, 1]
            m = 0
            for k in range(n_obs):
                if cp[i, k, 2] - radius <= r_safe:
                    away[i, m, 0] = p[i, 0] - cp[i, k, 0]
                    away[i, m, 1] = p[i, 1] - cp[i, k, 1]
                    m += 1
            n_away[i] = m
            mr = 0
            if r_robot > 0.0:
                for j in range(n):
                    if j != i and pair[i, j] - 2.0 * radius <= r_robot:
                        robots[i, mr, 0] = p[i, 0] - p[j, 0]
                        robots[i, mr, 1] = p[i, 1] - p[j, 1]
                        mr += 1
            n_robots[i] = mr
        # --- control, robot by robot, from local information (the law's one per-robot step)
        for i in range(n):
            for k in range(nbr_cnt[i]):
                j = nbr[i, k]
                znb[k, 0] = state[j, R.ZETA_X]
                znb[k, 1] = state[j, R.ZETA_Y]
                if mode == 2:
                    enb[k, 0] = est[j, 0]
                    enb[k, 1] = est[j, 1]
            u[i, 0], u[i, 1] = R.robot_step(
                i, p, rel, valid, away, n_away, robots, n_robots, znb, enb, cx, cy, nbr_w, nbr_cnt,
                desired_rel, dofs, ref_path, ref_cum, c_f, state, new_state, wbuf, scratch, prm,
            )
        # --- log the state this control acted on
        if logging and step % log_every == 0:
            row = step // log_every
            for i in range(n):
                log[row, i, 0] = p[i, 0]
                log[row, i, 1] = p[i, 1]
                log[row, i, 4] = u[i, 0]
                log[row, i, 5] = u[i, 1]
                log_zeta[row, i, 0] = state[i, R.ZETA_X]
                log_zeta[row, i, 1] = state[i, R.ZETA_Y]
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
        state, new_state = new_state, state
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
    c_f: np.ndarray,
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
            c_f,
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
