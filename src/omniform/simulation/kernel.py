"""The fused batch kernel: every episode of a batch stepped with ideal sensing in compiled code.

Episodes are independent, so the kernel runs them in parallel (``prange``) and each one steps
until it finishes (done masks are per episode: a finished episode costs nothing more). Within an
episode every step does, in order: observe (closest obstacle points, neighbour relative positions)
→ score (:mod:`omniform.simulation.scoring`) → control each robot from its local observation with
the reactive law's one per-robot step (:func:`omniform.control.reactive.step.robot_step`, inlined)
→ actuator model → integrate (explicit Euler). The stepped engine (:mod:`omniform.simulation.stepper`)
calls the same step through the law's batch part with other sensing and plants. Runs that use
none of its comms, failure, safety filter and payload machinery take its lean path
instead (:mod:`omniform.simulation.lean`, the same results bit for bit).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.comms import channel as CH  # noqa: N812
from omniform.comms import team as T  # noqa: N812
from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.reference import path_point
from omniform.control.safety import guard as G  # noqa: N812
from omniform.control.safety import params as SP  # noqa: N812
from omniform.core.jit import njit_borrowed
from omniform.models.actuator import actuate
from omniform.planning import takeover as TK  # noqa: N812
from omniform.simulation import payload as PL  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.near import new_near, observe_obstacles, pair_cutoff, robot_pairs, scoring_cutoff
from omniform.simulation.scoring import score_finish, score_init, score_step

LOG_FIELDS = 6  # px, py, vx, vy, ux, uy per robot; zeta logged separately
MSG_FIELDS = 6  # what a robot broadcasts each step: ζ (2), its centroid estimate (2), its velocity (2)
#: an episode's link counters (``comms.channel.STATS_SIZE``) then its team record (``comms.team``)
LINK_STATS = CH.STATS_SIZE + T.TEAM_SIZE


@njit(cache=True, nogil=True, error_model="numpy")
def _workspace(
    p0: np.ndarray, kmax: int, n_obs: int, sprm: np.ndarray, payload: tuple, pay: np.ndarray
) -> tuple[Any, ...]:
    """The work arrays of one episode (what :func:`_episode_loop` unpacks), from its start p0 (N, 2);
    the payload check's tables with the episode's payload state ``pay``, then the neighbours
    ideal sensing sees (all)."""
    n = p0.shape[0]
    state = np.zeros((n, R.STATE_SIZE))
    for i in range(n):
        state[i, R.FIRST] = 1.0
    s_vel, s_known, s_state, s_next, s_rows, s_poly, _ = G.new_tables(n, n_obs, n, sprm)
    return (
        p0.copy(),  # p
        p0.copy(),  # p_old
        np.zeros((n, 2)),  # v
        np.zeros((n, 2)),  # u
        state,
        np.zeros((n, R.STATE_SIZE)),  # new_state
        np.zeros((n, 2)),  # est: broadcast centroid estimates
        np.zeros((n, kmax, 2)),  # rel
        np.zeros((kmax, 2)),  # znb: one robot's neighbours' ζ
        np.zeros((kmax, 2)),  # enb: their estimates
        np.ones((n, kmax), dtype=np.bool_),  # valid: ideal sensing sees every neighbour
        np.zeros(kmax),  # wbuf
        np.zeros((n, max(n_obs, 1), 2)),  # away
        np.zeros(n, dtype=np.int64),  # n_away
        np.zeros((n, max(n, 1), 2)),  # robots
        np.zeros(n, dtype=np.int64),  # n_robots
        np.zeros((max(n_obs, n, 1), 2)),  # scratch
        np.zeros((n, max(n_obs, 1), 3)),  # cp: closest obstacle points
        new_near(n),  # near: the robots near each robot (simulation.near)
        s_vel,  # the safety filter's tables (control.safety.guard)
        s_known,
        s_state,
        s_next,
        s_rows,
        s_poly,
        (payload[0], payload[1], payload[2], pay),  # carry: the payload check (simulation.payload)
        np.ones((n, kmax), dtype=np.bool_),  # sees: ideal sensing sees every neighbour (comms' input)
        np.zeros((n, max(n_obs, 1)), dtype=np.bool_),  # s_static: ideal sensing gives closest points only
    )


@njit(cache=True, inline="always", error_model="numpy")
def _reset_stats(sstats: np.ndarray) -> None:
    """The safety filter's per-robot statistics (N, STAT_SIZE) at the start of an episode."""
    for i in range(sstats.shape[0]):
        for a in range(G.STAT_SIZE):
            sstats[i, a] = 0.0
        sstats[i, G.H_MIN] = math.inf


@njit(cache=True, inline="always", error_model="numpy")
def _log_step(
    row: int,
    p: np.ndarray,
    u: np.ndarray,
    state: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    ref_min: float,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
) -> None:
    """Log row ``row``: the state this step's control acted on (positions, commands, ζ, reference);
    element by element (slice assignment needs reference counting, off in the episode loop)."""
    for i in range(p.shape[0]):
        for a in range(2):
            log[row, i, a] = p[i, a]
            log[row, i, 4 + a] = u[i, a]
            log_zeta[row, i, a] = state[i, R.ZETA_X + a]
    log_ref[row, 0], log_ref[row, 1] = path_point(ref_path, ref_cum, ref_min)


@njit_borrowed()
def _episode_loop(
    work: tuple[Any, ...], links: tuple[Any, ...], dofs: np.ndarray, dstar0: np.ndarray,
    desired_rel: np.ndarray, nbr: np.ndarray, nbr_w: np.ndarray, nbr_cnt: np.ndarray, kinds: np.ndarray,
    circles: np.ndarray, segs: np.ndarray, seg_range: np.ndarray, offsets: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, goal_path: np.ndarray, prm: np.ndarray, c_f: np.ndarray, sprm: np.ndarray,
    n_steps: int, log_every: int, sc: np.ndarray, path_len: np.ndarray, dist_err: np.ndarray,
    sstats: np.ndarray, log: np.ndarray, log_zeta: np.ndarray, log_ref: np.ndarray, logging: bool,
    start: int, take_after: float, since: float,
) -> int:
    """Run one episode to its end on the work arrays of :func:`_workspace`, writing its score and
    (optionally) a log; returns −1. Arguments as :func:`simulate_batch` for one episode.

    ``start``: the step to go on from (0: a new episode; else the step :func:`_episode_loop` returned,
    whose observation and score are in the work arrays and ``sc`` already). ``take_after``: with the
    centroid's progress stalled for longer than this (s, since the later of its last progress and
    ``since``) the loop returns that step instead, its state in the work tuple's own tables, for the
    planner to take over (``planning.takeover``); inf: never.

    Compiled without numba's reference counting (it allocates nothing): in a loop this hot the
    atomic reference-count updates of every array handed to a function or sliced cost as much as
    the arithmetic (BENCHMARKS.md, "the per-robot step and reference counting").

    ``links``: (cprm, fail_step, edge_tag, score_from, seed, msgs, chan, team, tvel, tnbr) — the
    episode's ``comms`` (``comms.plan.LinkPlan``, its seed, its message table (N, MSG_FIELDS), link
    tables, team tables and held-velocity tables; ``comms.team``). With comms off (cprm[C_ON] = 0)
    none of it is touched.
    """
    (
        p, p_old, v, u, state, new_state, est, rel, znb, enb, valid, wbuf, away, n_away, robots, n_robots,
        scratch, cp, near, s_vel, s_known, s_state, s_next, s_rows, s_poly, carry, sees, s_static,
    ) = work
    linked = links[0][CH.C_ON] > 0.5
    fail_step = links[1]
    survivors = (fail_step, links[3], dofs)
    cut = pair_cutoff(prm, sprm)
    if start == 0:
        score_init(sc)
        _reset_stats(sstats)
    for step in range(start, n_steps + 1):
        fresh = start == 0 or step > start
        if fresh:
            observe_obstacles(p, kinds, circles, segs, seg_range, offsets[step], cp)
            robot_pairs(p, scoring_cutoff(cut, sc[S.M_MIN_SEPARATION]), near)
        ref_min = _ref_min(step, state, fail_step)
        if fresh:
            if not PL.carried(step, p, carry, score_step(  # the payload check sees every scored step
                step, p, p_old, cp, near, kinds, circles, segs, seg_range, offsets[step], nbr, nbr_cnt,
                desired_rel, dstar0, survivors, ref_min, ref_path, ref_cum, goal_path, prm, sc, dist_err,
            )):
                break
            if step == n_steps:
                break
            if step * prm[P.DT] - max(sc[S.S_BEST_T], since) > take_after:
                return _hand_back(step, state, s_state, work)
        cx, cy = _broadcasts(p, state, dofs, prm, est, ref_path, ref_cum)
        _observe(p, kinds.shape[0], cp, near, nbr, nbr_cnt, prm, sprm, rel, away, n_away, robots, n_robots)
        # --- control, robot by robot, from local information (the law's one per-robot step); the
        # applied velocity v is the robots' measured own velocity
        safety = (v, s_vel, s_known, s_state, s_next, s_rows, s_poly, sprm, sstats, s_static, nbr)
        if linked:
            cprm, fail_step, edge_tag, _, seed, msgs, chan, team, tvel, tnbr = links
            R.linked_team_step(
                step, (cprm, fail_step, edge_tag, seed, msgs, chan, team, tvel, tnbr), p, rel, sees, valid,
                away, n_away, robots, n_robots, cx, cy, nbr, nbr_cnt, desired_rel, dofs, ref_path, ref_cum,
                c_f, prm, state, new_state, est, u, safety, znb, enb, wbuf, scratch,
            )
        else:
            R.team_step(
                p, rel, valid, away, n_away, robots, n_robots, cx, cy, nbr, nbr_w, nbr_cnt, desired_rel, dofs,
                ref_path, ref_cum, c_f, prm, state, new_state, est, u, safety, znb, enb, wbuf, scratch,
            )
        row = step // log_every if logging and step % log_every == 0 else -1
        if row >= 0:
            _log_step(row, p, u, state, ref_path, ref_cum, ref_min, log, log_zeta, log_ref)
        _integrate(u, v, p, p_old, path_len, prm, log, row)
        state, new_state = new_state, state
        s_state, s_next = s_next, s_state
    score_finish(sc, p, prm)
    return -1


@njit(cache=True, inline="always", error_model="numpy")
def _hand_back(step: int, state: np.ndarray, s_state: np.ndarray, work: tuple[Any, ...]) -> int:
    """``step``, with the current law and filter state tables copied into the work tuple's own
    (``work[4]``, ``work[21]``) after an odd number of swaps, element by element (no reference
    counting): where :func:`_episode_loop` goes on from after a takeover."""
    if step % 2 == 1:
        for i in range(state.shape[0]):
            for a in range(state.shape[1]):
                work[4][i, a] = state[i, a]
            for a in range(s_state.shape[1]):
                work[21][i, a] = s_state[i, a]
    return step


@njit(cache=True, inline="always", error_model="numpy")
def _ref_min(step: int, state: np.ndarray, fail_step: np.ndarray) -> float:
    """The least advanced reference arc length of the robots alive at ``step`` (the scorer's path
    progress; a dead robot's reference stopped with it)."""
    ref_min = state[0, R.REF_S] if step < fail_step[0] else math.inf
    for i in range(1, state.shape[0]):
        if step < fail_step[i]:
            ref_min = min(ref_min, state[i, R.REF_S])
    return ref_min


@njit(cache=True, inline="always", error_model="numpy")
def _broadcasts(
    p: np.ndarray, state: np.ndarray, dofs: np.ndarray, prm: np.ndarray, est: np.ndarray,
    ref_path: np.ndarray, ref_cum: np.ndarray,
) -> tuple[float, float]:
    """The coordinator's centroid (``centroid: coordinator``, the thesis' eq. 3.5; zeros for the
    other sources) and, in ``consensus`` mode, every robot's broadcast centroid estimate into
    ``est`` (N, 2)."""
    n = p.shape[0]
    mode = int(prm[P.CENTROID])
    cx = 0.0
    cy = 0.0
    if mode == 0:
        for i in range(n):
            cx += p[i, 0] / n
            cy += p[i, 1] / n
    if mode == 2:
        for i in range(n):
            est[i, 0], est[i, 1] = R.estimate(
                i, state, p[i, 0], p[i, 1], dofs[i], cx, cy, mode, ref_path, ref_cum
            )
    return cx, cy


@njit(cache=True, inline="always", error_model="numpy")
def _observe(
    p: np.ndarray,
    n_obs: int,
    cp: np.ndarray,
    near: tuple[Any, ...],
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    prm: np.ndarray,
    sprm: np.ndarray,
    rel: np.ndarray,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
) -> None:
    """Every robot's ideal local observation of the ``n_obs`` obstacles into the tables rel
    (N, K, 2), away (N, M, 2), robots (N, N, 2) and their counts: only the obstacles and robots
    within reach of the avoidance law (the step's own filter gives the same rows; this one is
    cheaper), or, with the safety filter on, within its ``range`` (the law's terms ignore the
    farther rows, in the same order); the robots from the ``near`` lists (``simulation.near``,
    made with :func:`~omniform.simulation.near.pair_cutoff`)."""
    n = p.shape[0]
    radius = prm[P.RADIUS]
    r_safe = prm[P.R_SAFE]
    r_robot = prm[P.ROBOT_SAFE]
    if sprm[SP.ENABLED] > 0.5:
        r_safe = max(r_safe, sprm[SP.RANGE])
        r_robot = max(r_robot, sprm[SP.RANGE])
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
            for a in range(near[2][i]):  # ascending j, as the all-pairs loop
                j = near[0][i, a]
                if near[1][i, a] - 2.0 * radius <= r_robot:
                    robots[i, mr, 0] = p[i, 0] - p[j, 0]
                    robots[i, mr, 1] = p[i, 1] - p[j, 1]
                    mr += 1
        n_robots[i] = mr


@njit(cache=True, inline="always", error_model="numpy")
def _integrate(
    u: np.ndarray,
    v: np.ndarray,
    p: np.ndarray,
    p_old: np.ndarray,
    path_len: np.ndarray,
    prm: np.ndarray,
    log: np.ndarray,
    row: int,
) -> None:
    """The actuator model on the commands u (N, 2) and one explicit Euler step of the positions p;
    the applied velocities v are logged in ``row`` (−1: not logged)."""
    dt = prm[P.DT]
    act_on = prm[P.ACT_ENABLED] > 0.5
    for i in range(p.shape[0]):
        v[i, 0], v[i, 1] = actuate(
            u[i, 0], u[i, 1], v[i, 0], v[i, 1], dt, act_on, prm[P.DEADZONE], prm[P.MIN_SPEED],
            prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
        )
        if row >= 0:
            log[row, i, 2] = v[i, 0]
            log[row, i, 3] = v[i, 1]
    for i in range(p.shape[0]):
        p_old[i, 0] = p[i, 0]
        p_old[i, 1] = p[i, 1]
        p[i, 0] += v[i, 0] * dt
        p[i, 1] += v[i, 1] * dt
        path_len[i] += math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2) * dt


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def simulate_batch(
    p0: np.ndarray, dofs: np.ndarray, dstar0: np.ndarray, desired_rel: np.ndarray, nbr: np.ndarray,
    nbr_w: np.ndarray, nbr_cnt: np.ndarray, kinds: np.ndarray, circles: np.ndarray, segs: np.ndarray,
    seg_range: np.ndarray, offsets: np.ndarray, ref_path: np.ndarray, ref_cum: np.ndarray,
    goal_path: np.ndarray, prm: np.ndarray, c_f: np.ndarray, sprm: np.ndarray, n_steps: int, log_every: int,
    log_slot: np.ndarray, sc: np.ndarray, path_len: np.ndarray, dist_err: np.ndarray, sstats: np.ndarray,
    payload: tuple[np.ndarray, np.ndarray, np.ndarray], pay: np.ndarray, log: np.ndarray,
    log_zeta: np.ndarray, log_ref: np.ndarray, links: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    seeds: np.ndarray, link_stats: np.ndarray, takeover: tuple[Any, ...], taken: np.ndarray,
) -> None:
    """Every episode of a batch, in parallel, each stepped until it ends.

    Args:
        p0: (B, N, 2) start positions.
        dofs: (N, 2) desired offsets p*_cen − p*_i (``control.reactive.batch.desired_offsets``).
        dstar0: (N,) desired distances to robot 0 (``simulation.scoring.formation_constants``).
        desired_rel: (N, Kmax, 2) p*_j − p*_i for each neighbour slot.
        nbr, nbr_w, nbr_cnt: neighbour table (see ``formation.graph.neighbour_table``).
        kinds, circles, segs, seg_range: the world (see ``world.world.World``).
        offsets: (n_steps + 1, K, 2) obstacle displacement at each step.
        ref_path, ref_cum: (W, 2) centroid reference path and its cumulative arc lengths.
        goal_path: (W', 2) the goal's waypoints for the scorer, (0, 2) for a point goal.
        prm: parameter vector (``control.params``); c_f: (N,) each robot's effective formation gain
            (``control.gains``); sprm: the safety filter's (``control.safety.params``).
        n_steps, log_every: horizon and logging period in steps.
        log_slot: (B,) the log row of each episode, −1 for an unlogged one.
        sc: (B, score_size(W')) output (``simulation.scoring``); path_len: (B, N) output; dist_err:
            (B, N, 2) output sums of the |‖p_j − p_0‖ − ‖p*_j − p*_0‖| error and its square;
            sstats: (B, N, STAT_SIZE) output safety filter counters (``control.safety.guard``).
        payload: the payload check's tables (``simulation.payload.payload_tables``; off unless its
            ENABLED entry is set); pay: (B, payload.STATE_SIZE) output, each episode's payload state.
        log: (L, T, N, 6), log_zeta: (L, T, N, 2), log_ref: (L, T, 2) outputs of the logged episodes.
        links: (cprm, fail_step, edge_tag, score_from) of ``comms.plan.LinkPlan``; seeds: (B,) the
            episodes' seeds; link_stats: (B, LINK_STATS) output link counters and team record.
        takeover: the planner's tables (``planning.takeover.takeover_tables``; used only with
            prm[TAKEOVER] finite); taken: (B, 3) output, per episode the takeovers, the time of the
            first (NaN: none; set by the caller) and the attempts that found no path.
    """
    kmax = nbr.shape[1]
    n_obs = kinds.shape[0]
    cprm, fail_step, edge_tag, score_from = links
    n = p0.shape[1]
    on = cprm[CH.C_ON] > 0.5
    for b in prange(p0.shape[0]):
        slot = log_slot[b]
        s = max(slot, 0)
        work = _workspace(p0[b], kmax, n_obs, sprm, payload, pay[b])
        chan = CH.new_channel(n if on else 1, kmax if on else 1, MSG_FIELDS, cprm)
        team = T.new_team(nbr_w)
        tvel, tnbr = T.velocity_tables(n if on else 1, kmax if on else 1)
        ep_links = (
            cprm, fail_step, edge_tag, score_from, seeds[b], np.zeros((n, MSG_FIELDS)), chan, team, tvel, tnbr
        )
        take = prm[P.TAKEOVER]
        rp, rc = ref_path, ref_cum
        k = 0
        since = -math.inf
        while k >= 0:
            k = _episode_loop(
                work, ep_links, dofs, dstar0, desired_rel, nbr, nbr_w, nbr_cnt, kinds, circles, segs,
                seg_range, offsets, rp, rc, goal_path, prm, c_f, sprm, n_steps, log_every, sc[b], path_len[b],
                dist_err[b], sstats[b], log[s], log_zeta[s], log_ref[s], slot >= 0, k, take, since,
            )
            if k < 0:
                break
            # the planner takes over (planning.takeover): a path from the centroid as it is now
            rp, rc, take, since = TK.take_over(
                takeover, k, work[0], work[4], (fail_step, score_from, dofs), sc[b], goal_path, prm, kinds,
                circles, segs, seg_range, offsets[k], taken[b], rp, rc, take,
            )
        for a in range(CH.STATS_SIZE):
            link_stats[b, a] = chan[6][a]
        for a in range(T.TEAM_SIZE):
            link_stats[b, CH.STATS_SIZE + a] = team[2][a]
