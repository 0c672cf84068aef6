"""The reactive law as the batch part of the stepped engine: every robot of every episode through
:func:`omniform.control.reactive.step.robot_step`, episodes in parallel."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from omniform.comms import channel as CH  # noqa: N812
from omniform.comms import team as T  # noqa: N812
from omniform.comms.plan import episode_summary
from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.safety import guard as G  # noqa: N812
from omniform.control.safety import params as SP  # noqa: N812
from omniform.core.jit import njit_borrowed
from omniform.core.types import Observation, Odometry, Setup
from omniform.planning.takeover import References

MSG_FIELDS = 6  # what a robot broadcasts each step: ζ (2), its centroid estimate (2), its velocity (2)


def desired_offsets(desired: np.ndarray) -> np.ndarray:
    """(N, 2) p*_cen − p*_i for every robot i (desired: (N, 2) p*), summed in the fused kernel's order
    so that every engine computes the same centroid estimates to the last bit."""
    n = desired.shape[0]
    cen = [sum(desired[j, a] / n for j in range(n)) for a in range(2)]
    return np.array([[cen[a] - desired[i, a] for a in range(2)] for i in range(n)]).reshape(n, 2)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def step_batch(
    odom: np.ndarray, centroid: np.ndarray, rel: np.ndarray, rel_valid: np.ndarray, away: np.ndarray,
    away_count: np.ndarray, robots: np.ndarray, robots_count: np.ndarray, nbr: np.ndarray,
    nbr_w: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_paths: np.ndarray,
    ref_cums: np.ndarray, c_f: np.ndarray, prm: np.ndarray, active: np.ndarray, state: np.ndarray,
    new_state: np.ndarray, u: np.ndarray, vel: np.ndarray,
    s_tables: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], sprm: np.ndarray,
    step: int, links: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], chan: tuple[np.ndarray, ...],
    team: tuple[np.ndarray, np.ndarray, np.ndarray], work: tuple[np.ndarray, ...],
) -> None:
    """:func:`~omniform.control.reactive.step.robot_step` for every robot of every running episode.

    Args:
        odom: (B, N, 2) each robot's own position; centroid: (B, 2) the coordinator's centroid.
        rel ... robots_count: the observation (``core.types.Observation``).
        nbr, nbr_w, nbr_cnt, desired_rel: the graph; dofs: (N, 2) p*_cen − p*_i.
        ref_paths, ref_cums: (B, P, 2 or 4) and (B, P) each episode's centroid reference and its arc
            lengths (:class:`References`); c_f: (N,) effective formation gains.
        prm: parameters; active: (B,) bool.
        state: (B, N, STATE_SIZE) updated in place (``new_state`` is work space of the same shape).
        u: (B, N, 2) output commands.
        vel: (B, N, 2) the robots' measured own velocities (odometry, m/s).
        s_tables: the safety filter's (robots_vel, robots_vel_known, state, new_state, stats,
            away_static), each
            (B, ...) (``control.safety.guard.BatchTables``; state updated in place); sprm: its
            parameters.
        step: the control step; links: (cprm, fail_step, edge_tag, seeds (B,)) of ``comms``;
            chan, team: the episodes' link and team tables (``comms.team.batch_tables``), used
            with comms on only (``control.reactive.step.linked_team_step``).
        work: each episode's work space, made once, so that a step allocates nothing: the law's
            (:func:`episode_work`) and the filter's rows and polygons (``BatchTables.rows, poly``).
    """
    n = odom.shape[1]
    linked = links[0][CH.C_ON] > 0.5
    kmax = max(nbr.shape[1], 1)
    mode = int(prm[P.CENTROID])
    s_vel, s_known, s_state, s_next, s_stats, s_static = s_tables
    w_znb, w_enb, w_wbuf, w_scratch, w_est, w_rows, w_poly = work
    for b in prange(odom.shape[0]):
        if not active[b]:
            continue
        znb, enb, wbuf, scratch, est = w_znb[b], w_enb[b], w_wbuf[b], w_scratch[b], w_est[b]
        st = state[b]
        nst = new_state[b]
        s_rows, s_poly = w_rows[b], w_poly[b]
        ref_path, ref_cum = ref_paths[b], ref_cums[b]
        safety = (vel[b], s_vel[b], s_known[b], s_state[b], s_next[b], s_rows, s_poly, sprm, s_stats[b],
                  s_static[b], nbr)
        if mode == 2:
            for i in range(n):
                est[i, 0], est[i, 1] = R.estimate(
                    i, st, odom[b, i, 0], odom[b, i, 1], dofs[i], centroid[b, 0], centroid[b, 1], mode,
                    ref_path, ref_cum,
                )
        if linked:
            ch = (chan[0][b], chan[1][b], chan[2][b], chan[3][b], chan[4][b], chan[5][b], chan[6][b])
            tvel, tnbr = T.velocity_tables(n, kmax)
            comms = (links[0], links[1], links[2], links[3][b], np.zeros((n, MSG_FIELDS)), ch,
                     (team[0][b], team[1][b], team[2][b]), tvel, tnbr)  # fmt: skip
            _linked_episode(
                step, comms, odom[b], rel[b], rel_valid[b], rel_valid[b].copy(), away[b], away_count[b],
                robots[b], robots_count[b], centroid[b, 0], centroid[b, 1], nbr, nbr_cnt, desired_rel, dofs,
                ref_path, ref_cum, c_f, prm, st, nst, est, u[b], safety, znb, enb, wbuf, scratch,
            )
        else:
            _episode(
                odom[b], rel[b], rel_valid[b], away[b], away_count[b], robots[b], robots_count[b],
                centroid[b, 0], centroid[b, 1], nbr, nbr_w, nbr_cnt, desired_rel, dofs, ref_path, ref_cum,
                c_f, prm, st, nst, est, u[b], safety, znb, enb, wbuf, scratch,
            )
        _commit(st, nst, s_state[b], s_next[b], sprm[SP.ENABLED] > 0.5)


# The law of one episode is a function of its own, not inlined into step_batch's parallel loop: in
# that loop (numba's parfor, with reference counting) the safety filter's least barrier value was
# never recorded (min_barrier None in every stepped run), and without reference counting the law
# runs about 7 % faster (the fused kernel's reason, core.jit.njit_borrowed).
@njit_borrowed()
def _episode(
    odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, away: np.ndarray, n_away: np.ndarray,
    robots: np.ndarray, n_robots: np.ndarray, cx: float, cy: float, nbr: np.ndarray, nbr_w: np.ndarray,
    nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, c_f: np.ndarray, prm: np.ndarray, state: np.ndarray, new_state: np.ndarray,
    est: np.ndarray, u: np.ndarray, safety: tuple[Any, ...], znb: np.ndarray, enb: np.ndarray,
    wbuf: np.ndarray, scratch: np.ndarray,
) -> None:
    """:func:`~omniform.control.reactive.step.team_step` of one episode (its arguments)."""
    R.team_step(
        odom, rel, valid, away, n_away, robots, n_robots, cx, cy, nbr, nbr_w, nbr_cnt, desired_rel, dofs,
        ref_path, ref_cum, c_f, prm, state, new_state, est, u, safety, znb, enb, wbuf, scratch,
    )


@njit_borrowed()
def _linked_episode(
    step: int, comms: tuple[Any, ...], odom: np.ndarray, rel: np.ndarray, sees: np.ndarray, valid: np.ndarray,
    away: np.ndarray, n_away: np.ndarray, robots: np.ndarray, n_robots: np.ndarray, cx: float, cy: float,
    nbr: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, c_f: np.ndarray, prm: np.ndarray, state: np.ndarray, new_state: np.ndarray,
    est: np.ndarray, u: np.ndarray, safety: tuple[Any, ...], znb: np.ndarray, enb: np.ndarray,
    wbuf: np.ndarray, scratch: np.ndarray,
) -> None:
    """:func:`~omniform.control.reactive.step.linked_team_step` of one episode (its arguments; the
    caller allocates its tables)."""
    R.linked_team_step(
        step, comms, odom, rel, sees, valid, away, n_away, robots, n_robots, cx, cy, nbr, nbr_cnt,
        desired_rel, dofs, ref_path, ref_cum, c_f, prm, state, new_state, est, u, safety, znb, enb, wbuf,
        scratch,
    )



def episode_work(episodes: int, robots: int, kmax: int, m: int, r: int) -> tuple[np.ndarray, ...]:
    """The law's part of :func:`step_batch`'s work space for B episodes of N robots, K = ``kmax``
    neighbour slots and observation widths m (``away``) and r (``robots``): per episode the
    neighbours' ζ and estimates (K, 2), weights (K,), scratch (max(m, r, 1), 2) and centroid
    estimates (N, 2) (zero unless the robots estimate the centroid)."""
    b, k = int(episodes), max(int(kmax), 1)
    return (
        np.zeros((b, k, 2)), np.zeros((b, k, 2)), np.zeros((b, k)), np.zeros((b, max(m, r, 1), 2)),
        np.zeros((b, robots, 2)),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _commit(st: np.ndarray, nst: np.ndarray, s_st: np.ndarray, s_nst: np.ndarray, filtered: bool) -> None:
    """One episode's next state rows (N, ·) become its current ones; the filter's only if it ran."""
    for i in range(st.shape[0]):
        for a in range(st.shape[1]):
            st[i, a] = nst[i, a]
    if filtered:
        for i in range(s_st.shape[0]):
            for a in range(s_st.shape[1]):
                s_st[i, a] = s_nst[i, a]


class ReactiveController:
    """The reactive law (eqs. 3.2–3.11) for every robot of a batch (``core.parts.Controller``).

    Attributes:
        state: (B, N, STATE_SIZE) every robot's state row (``control.reactive.step``).
        zeta: (B, N, 2) ζ (a view of ``state``); ref_s: (B, N) reference progress (a view).
        references: every episode's reference (``planning.takeover.References``; the stepper scores
            on it).
    """

    def __init__(self, setup: Setup):
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.compiled = c
        self.state = R.initial_state((b, n))
        self._work = np.zeros_like(self.state)
        self.zeta = self.state[..., R.ZETA_X : R.ZETA_Y + 1]
        self.ref_s = self.state[..., R.REF_S]
        self.abort = np.zeros(b, dtype=np.int64)
        self.u = np.zeros((b, n, 2))
        self.omega = np.zeros((b, n))
        self.dofs = desired_offsets(c.desired)
        self.safety = G.BatchTables(c.safety, b, n)
        lk = c.links
        self.links = (lk.params, lk.fail_step, lk.edge_tag, np.asarray(setup.seeds, dtype=np.int64))
        self.chan, self.team = T.batch_tables(b, c.nbr_w, MSG_FIELDS, lk.params)
        self.references = References(c.ref_path, c.ref_cum, b)
        self._ework: tuple[tuple[int, int], tuple[np.ndarray, ...]] | None = None

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        a, b, c = self.step_args(odom, obs, centroid)
        step_batch(*a, active, *b, step, *c)  # type: ignore[call-arg]
        return self.u, self.omega

    def step_args(
        self, odom: Odometry, obs: Observation, centroid: np.ndarray
    ) -> tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]:
        """:func:`step_batch`'s arguments before ``active``, between it and ``step``, and after
        ``step`` (the tables it reads and writes in place; ``simulation.stretch`` steps with them)."""
        c = self.compiled
        widths = (obs.away.shape[2], obs.robots.shape[2])
        sf = self.safety.for_widths(*widths)
        if self._ework is None or self._ework[0] != widths:
            b, n = self.state.shape[:2]
            self._ework = widths, (*episode_work(b, n, c.nbr.shape[1], *widths), sf.rows, sf.poly)
        before = (
            odom.position, centroid, obs.rel, obs.rel_valid, obs.away, obs.away_count, obs.robots,
            obs.robots_count, c.nbr, c.nbr_w, c.nbr_cnt, c.desired_rel, self.dofs, self.references.paths,
            self.references.cums, c.c_f, c.params,
        )
        static = sf.static_rows(obs.away_static)
        tables = (sf.robots_vel, sf.robots_vel_known, sf.state, sf.new_state, sf.stats, static)
        return before, (self.state, self._work, self.u, odom.velocity, tables, sf.prm), (
            self.links, self.chan, self.team, self._ework[1],
        )

    def take_over(self, b: int, path: np.ndarray, cum: np.ndarray) -> None:
        """Episode b's reference becomes ``path`` (M, 2) with arc lengths ``cum`` (M,): the planner took
        over (``planning.takeover.plan_takeover``); every robot restarts its progress and group PID
        on it (``state[b]``, as the fused kernel's ``hand_over``)."""
        R.restart_reference(self.state[b])
        self.references.set(b, path, cum)

    def episode_extras(self, b: int) -> dict[str, Any]:
        stats = T.batch_summary(self.chan, self.team, b)
        return {**self.safety.episode_summary(b), **episode_summary(self.compiled.links, stats)}
