"""The team's side of the links, per episode, in compiled code: one exchange of messages per
control step, failure detection and the rewiring of the graph (docs/comms.md).

:func:`exchange` is what an engine calls once per step, after every robot wrote the message it
broadcasts (row j of ``msgs`` (N, F)), and before the robots step:

1. every robot still alive sends its message on every link from it (``channel.transmit``; a dead
   robot sends nothing), and every link delivers what is due (``channel.deliver``);
2. a robot none of whose live graph neighbours has a fresh message from it (``channel.fresh``) is
   *declared dead*: its edges get weight 0, the edges the rewiring rule adds for its death
   (``comms.plan``) weight 1, and the whole team holds still for ``rewire_hold`` s.

:func:`link_view` then gives a receiver what it uses of a link: the held message and whether the
link counts (fresh and an edge of the current graph). A link that does not count is handled by the
law exactly as a neighbour its sensing does not see (``rel_valid`` False: formation weight 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from omniform.comms import channel as C  # noqa: N812

# an episode's team record
(T_HOLD_UNTIL, T_REWIRED_AT, T_DECLARED) = range(3)
TEAM_SIZE = 3


@njit(cache=True, nogil=True)
def new_team(nbr_w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An episode's team tables: (weights (N, K) the current graph's, a copy of ``nbr_w``;
    declared (N,) bool; record (TEAM_SIZE,): hold-until step, rewiring time (s, −1 none), robots
    declared dead)."""
    rec = np.zeros(TEAM_SIZE)
    rec[T_REWIRED_AT] = -1.0
    return nbr_w.copy(), np.zeros(nbr_w.shape[0], dtype=np.bool_), rec


@njit(cache=True, inline="always")
def exchange(
    step: int,
    msgs: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    edge_tag: np.ndarray,
    fail_step: np.ndarray,
    chan: tuple[np.ndarray, ...],
    team: tuple[np.ndarray, np.ndarray, np.ndarray],
    cprm: np.ndarray,
    seed: int,
) -> bool:
    """One step of the links and of failure detection (module docstring); True while the team holds.

    Args:
        step: the control step; msgs: (N, F) what each robot broadcasts this step.
        nbr, nbr_cnt: the neighbour table (with the rewiring slots); edge_tag: (N, K) −1 or the
            robot whose death switches the slot on (``comms.plan.LinkPlan``).
        fail_step: (N,) the step from which each robot is dead.
        chan: the episode's link tables (``channel.new_channel``); team: its :func:`new_team`.
        cprm: the channel's parameters; seed: the episode's seed.
    """
    n = nbr.shape[0]
    for i in range(n):
        if step >= fail_step[i]:
            continue
        for k in range(nbr_cnt[i]):
            j = nbr[i, k]
            if step < fail_step[j]:
                C.transmit(step, i, k, j, msgs, chan, cprm, seed)
            C.deliver(step, i, k, chan)
    w, declared, rec = team
    for j in range(n):
        if not declared[j] and _silent(step, j, nbr, nbr_cnt, fail_step, chan, w, declared, cprm):
            _declare(step, j, nbr, nbr_cnt, edge_tag, w, declared, rec, cprm)
    for i in range(n):
        if not declared[i] and step >= fail_step[i]:
            continue
        for k in range(nbr_cnt[i]):
            if not C.fresh(step, i, k, chan, cprm) and w[i, k] > 0.0:
                chan[6][C.N_STALE] += 1.0
    return step < rec[T_HOLD_UNTIL]


@njit(cache=True, inline="always")
def _silent(
    step: int,
    j: int,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    fail_step: np.ndarray,
    chan: tuple[np.ndarray, ...],
    w: np.ndarray,
    declared: np.ndarray,
    cprm: np.ndarray,
) -> bool:
    """Whether robot j has live graph neighbours and none of them heard from it for ``max_age``
    (counted from the start before its first message: the first ones are still on their way)."""
    watchers = 0
    for kj in range(nbr_cnt[j]):
        i = nbr[j, kj]
        if declared[i] or step >= fail_step[i]:
            continue
        for k in range(nbr_cnt[i]):
            if nbr[i, k] == j and w[i, k] > 0.0:
                if not C.silent(step, i, k, chan, cprm):
                    return False
                watchers += 1
    return watchers > 0


@njit(cache=True, inline="always")
def _declare(
    step: int,
    j: int,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    edge_tag: np.ndarray,
    w: np.ndarray,
    declared: np.ndarray,
    rec: np.ndarray,
    cprm: np.ndarray,
) -> None:
    """Robot j is dead to the team: drop its edges, switch on the ones its death adds, hold."""
    declared[j] = True
    for i in range(nbr.shape[0]):
        for k in range(nbr_cnt[i]):
            if i == j or nbr[i, k] == j:
                w[i, k] = 0.0
            elif edge_tag[i, k] == j and not declared[i] and not declared[nbr[i, k]]:
                w[i, k] = 1.0
    rec[T_HOLD_UNTIL] = step + round(cprm[C.C_HOLD] / cprm[C.C_DT])
    if rec[T_REWIRED_AT] < 0.0:
        rec[T_REWIRED_AT] = step * cprm[C.C_DT]
    rec[T_DECLARED] += 1.0


@njit(cache=True, inline="always")
def link_view(
    step: int, i: int, k: int, chan: tuple[np.ndarray, ...], w: np.ndarray, cprm: np.ndarray
) -> bool:
    """Whether receiver i's link k counts this step: fresh, and an edge of the current graph."""
    return w[i, k] > 0.0 and C.fresh(step, i, k, chan, cprm)


@njit(cache=True, inline="always")
def halted(step: int, i: int, fail_step: np.ndarray, holding: bool) -> bool:
    """Whether robot i gives no command this step: it is dead, or the team holds while it rewires."""
    return holding or step >= fail_step[i]


@njit(cache=True, inline="always")
def hold_rows(
    i: int, state: np.ndarray, new_state: np.ndarray, s_state: np.ndarray, s_next: np.ndarray
) -> None:
    """Robot i skips a step (:func:`halted`): its next law state row (``state``, ``new_state`` (N, S))
    and safety-filter row (``s_state``, ``s_next`` (N, S')) are its current ones."""
    for a in range(state.shape[1]):
        new_state[i, a] = state[i, a]
    for a in range(s_state.shape[1]):
        s_next[i, a] = s_state[i, a]


@njit(cache=True, nogil=True)
def velocity_tables(n: int, kmax: int) -> tuple[np.ndarray, np.ndarray]:
    """Work tables for the velocities a receiver holds of its neighbours (the safety filter's edge
    rows read ``vel[nbr[i, k]]``): (vel (N + N·K, 2): rows 0..N−1 the robots' own, row
    N + i·K + k what robot i holds of its slot k; nbr (N, K) those row numbers)."""
    nbr = np.empty((n, kmax), dtype=np.int64)
    for i in range(n):
        for k in range(kmax):
            nbr[i, k] = n + i * kmax + k
    return np.zeros((n + n * kmax, 2)), nbr


def batch_tables(
    episodes: int, nbr_w: np.ndarray, fields: int, cprm: np.ndarray
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The link tables (``channel.new_channel``) and team tables (:func:`new_team`) of B episodes,
    each array with a leading (B,) axis, for the stepped engine's parts (tiny when comms is off)."""
    on = cprm[C.C_ON] > 0.5
    n, k = nbr_w.shape
    one = C.new_channel(n if on else 1, k if on else 1, fields, cprm)
    chan = tuple(np.repeat(a[None], episodes if on else 1, axis=0) for a in one)
    w, declared, rec = new_team(nbr_w)
    team = (
        np.repeat(w[None], episodes, axis=0),
        np.repeat(declared[None], episodes, axis=0),
        np.repeat(rec[None], episodes, axis=0),
    )
    return chan, team


def batch_summary(chan: tuple[np.ndarray, ...], team: tuple[np.ndarray, ...], b: int) -> np.ndarray:
    """Episode b's link counters then team record (``comms.plan.episode_summary``'s ``stats``)."""
    if chan[6].shape[0] <= b:
        return np.zeros(C.STATS_SIZE + TEAM_SIZE)
    return np.concatenate([chan[6][b], team[2][b]])


@njit(cache=True, inline="always")
def coordinator_centroid(
    p: np.ndarray, dofs: np.ndarray, declared: np.ndarray, cx: float, cy: float
) -> tuple[float, float]:
    """The central coordinator's centroid (``centroid: coordinator``) once robots are declared dead:
    the survivors' mean of p_i + (p*_cen − p*_i) (where the whole formation's centroid would be,
    as the scorer judges it); (cx, cy) unchanged while nobody is. p, dofs: (N, 2); declared (N,)."""
    n = p.shape[0]
    alive = 0
    for i in range(n):
        if not declared[i]:
            alive += 1
    if alive == n or alive == 0:
        return cx, cy
    sx = 0.0
    sy = 0.0
    for i in range(n):
        if not declared[i]:
            sx += (p[i, 0] + dofs[i, 0]) / alive
            sy += (p[i, 1] + dofs[i, 1]) / alive
    return sx, sy
