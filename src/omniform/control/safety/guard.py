"""The safety filter as the laws' per-robot steps call it: :func:`guard`, its tables and the run
summary's per-episode keys.

A law's step computes its nominal command, then ``ux, uy = guard(i, ux, uy, odom, away, n_away,
robots, n_robots, safety, form)`` with ``safety`` the tuple of one episode's tables (:func:`new_tables`
gives the arrays; the tuple order is ``SAFETY_TUPLE``)::

    (vel, robots_vel, robots_vel_known, state, new_state, rows, poly, prm, stats, away_static, nbr)

``vel`` (R, 2) the robots' own measured velocities (m/s; NaN where none is measured),
``robots_vel`` (R, R', 2) / ``robots_vel_known`` (R, R') teammates' broadcast velocities where a
backend has them (the simulators pass none: every velocity is estimated from what the robot
senses), ``state``/``new_state`` the filter's state tables (read row i, write row i; the driver
swaps them after every robot's step, like the law's own), ``rows``/``poly`` work space, ``prm``
the filter's parameters (:func:`~omniform.control.safety.params.build_safety_params`) and
``stats`` (R, STAT_SIZE) the per-robot counters of the run summary (:func:`summary`) and
``away_static`` (R, M) bool the ``away`` rows to take as static (a scan's cluster edges: the
sensing's ``Observation.away_static``; all False for ideal sensing), ``nbr`` (R, K) int the graph
neighbours' rows of ``vel`` (their own measured velocities, as they broadcast them: a payload's
edge rows (B5) read them), or a (1, 0) table (:data:`NO_INDEX`) where ``vel`` has the robot's own
row only (the agents; B5 then takes the velocity the filter tracks, or the relayed one).

With the filter off (``prm[ENABLED]`` 0) :func:`guard` returns the nominal command and touches
nothing, so a law with the filter off computes exactly what it did without one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import ROW_SIZE
from omniform.control.safety.filter import BRAKING, FILTERED, LIMITED, row_count, safe_command
from omniform.control.safety.tracking import FIRST, HEADER, MATE_SLOT, OBS_SLOT

SAFETY_TUPLE = (
    "vel", "robots_vel", "robots_vel_known", "state", "new_state", "rows", "poly", "prm", "stats",
    "away_static", "nbr",
)
#: the ``nbr`` entry of a safety tuple whose ``vel`` has no teammates' rows
NO_INDEX = np.zeros((1, 0), dtype=np.int64)

#: per-robot counters: filter calls, commands changed by the speed/acceleration limits only, by a
#: barrier, brakings (no command met every constraint), least barrier value h (m)
CALLS, LIMITED_N, FILTERED_N, BRAKING_N, H_MIN = range(5)
STAT_SIZE = 5


@njit(cache=True, nogil=True, error_model="numpy")
def new_tables(
    n: int, m: int, r: int, prm: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fresh tables of one episode with n robots, ``away`` width m and ``robots`` width r (each at
    least 1): (robots_vel, robots_vel_known, state, new_state, rows, poly, stats); nothing seen yet,
    no broadcast velocities, counters zero and h_min = +inf."""
    m = max(m, 1)
    r = max(r, 1)
    width = HEADER + OBS_SLOT * m + MATE_SLOT * r
    state = np.zeros((n, width))
    for i in range(n):
        state[i, FIRST] = 1.0
    c = row_count(m, r, prm)
    stats = np.zeros((n, STAT_SIZE))
    for i in range(n):
        stats[i, H_MIN] = math.inf
    return (
        np.zeros((n, r, 2)), np.zeros((n, r), dtype=np.bool_), state, state.copy(), np.zeros((c, ROW_SIZE)),
        np.zeros((2, c + 1, 2)), stats,
    )


def no_edges(robots: int) -> tuple[Any, ...]:
    """The ``form`` argument of :func:`guard` for a caller with no graph neighbours to bound
    (every count 0): a payload's edge rows (``barrier.edge_rows``) are then left out."""
    n = max(int(robots), 1)
    table = np.zeros((n, 1, 2))
    return (table, np.zeros((n, 1), dtype=np.bool_), table, np.zeros(n, dtype=np.int64), 1.0, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def guard(
    i: int,
    ux: float,
    uy: float,
    odom: np.ndarray,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
    safety: tuple[Any, ...],
    form: tuple[Any, ...],
) -> tuple[float, float]:
    """Robot i's command after the safety filter (m/s), its filter state row and counters updated.

    Args:
        i: the robot; (ux, uy): its law's nominal command (m/s, world axes).
        odom: (R, 2) own positions (m); away: (R, M, 2) p_i − q, n_away: (R,); robots: (R, R', 2)
            p_i − p_j, n_robots: (R,) — the law's own observation tables.
        safety: the episode's tables (module docstring).
        form: (rel, valid, desired_rel, nbr_cnt, a, b): the law's graph-neighbour tables and the
            formation's shape, for a payload's edge bound (``barrier.edge_rows``).
    """
    vel, robots_vel, robots_vel_known, state, new_state, rows, poly, prm, stats, away_static, nbr = safety
    if prm[S.ENABLED] < 0.5:
        return ux, uy
    rel, valid, desired_rel, nbr_cnt, sa, sb = form
    x, y, status, h = safe_command(
        i, ux, uy, odom, vel, away, n_away, robots, n_robots, robots_vel, robots_vel_known, away_static,
        state, new_state, rows, poly, prm, (rel, valid, desired_rel, nbr_cnt, sa, sb, nbr),
    )
    stats[i, CALLS] += 1.0
    if status == LIMITED:
        stats[i, LIMITED_N] += 1.0
    elif status == FILTERED:
        stats[i, FILTERED_N] += 1.0
    elif status == BRAKING:
        stats[i, BRAKING_N] += 1.0
    if h < stats[i, H_MIN]:
        stats[i, H_MIN] = h
    return x, y


def summary(stats: np.ndarray) -> dict[str, Any]:
    """The run summary's safety keys of one episode from its counters (N, STAT_SIZE); {} when the
    filter never ran (off).

    Keys: ``safety_activity`` the share of robot-steps in which a barrier changed the command
    (filtered or braking), ``safety_limited`` the share changed by the speed or acceleration limit
    only, ``safety_braking`` robot-steps in which no command met every constraint (the robot
    braked at its limit), ``min_barrier`` the least barrier value h = d − b(c) (m) over the
    episode (None when nothing was ever sensed): ≥ 0 means every robot could always still stop
    outside the margin.
    """
    st = np.asarray(stats, dtype=np.float64).reshape(-1, STAT_SIZE)
    calls = float(st[:, CALLS].sum())
    if calls <= 0.0:
        return {}
    h = float(st[:, H_MIN].min())
    return {
        "safety_activity": float((st[:, FILTERED_N].sum() + st[:, BRAKING_N].sum()) / calls),
        "safety_limited": float(st[:, LIMITED_N].sum() / calls),
        "safety_braking": int(st[:, BRAKING_N].sum()),
        "min_barrier": h if math.isfinite(h) else None,
    }


def summaries(stats: np.ndarray) -> list[dict[str, Any]]:
    """:func:`summary` of every episode of a batch from its counters (B, N, STAT_SIZE); the
    episodes in which the filter never ran are found at once and get {} without a call each (a
    dict per episode was most of the summaries' time in a run of 10,000 short episodes)."""
    st = np.asarray(stats, dtype=np.float64)
    ran = st[:, :, CALLS].sum(axis=1) > 0.0
    return [summary(st[b]) if ran[b] else {} for b in range(st.shape[0])]


class BatchTables:
    """The safety filter's tables for B episodes of N robots (the stepped engine's batch parts),
    made for the observation's table widths on first use (:meth:`for_widths`).

    Attributes:
        prm: the parameter vector; enabled: whether the filter runs.
        robots_vel, robots_vel_known, state, new_state, stats: (B, ...) stacks of
            :func:`new_tables`' (the simulators broadcast no velocities: all estimated).
        rows, poly: (B, ...) each episode's work space of :func:`guard` (for a part that filters
            an episode's robots one after the other).
        away_static: (B, N, M) bool, all False: the rows taken as static when the observation
            marks none (:meth:`static_rows`).
    """

    def __init__(self, prm: np.ndarray, episodes: int, robots: int):
        self.prm = np.ascontiguousarray(prm, dtype=np.float64)
        self.enabled = bool(self.prm[S.ENABLED] > 0.5)
        self.episodes = int(episodes)
        self.robots = int(robots)
        self.widths: tuple[int, int] | None = None

    def for_widths(self, m: int, r: int) -> BatchTables:
        """Allocate (or keep) the tables for ``away`` width m and ``robots`` width r."""
        if self.widths != (m, r):
            one = new_tables(self.robots, m, r, self.prm)
            b = self.episodes
            self.robots_vel = np.zeros((b, *one[0].shape))
            self.robots_vel_known = np.zeros((b, *one[1].shape), dtype=np.bool_)
            self.state = np.repeat(one[2][None], b, axis=0)
            self.new_state = self.state.copy()
            self.stats = np.repeat(one[6][None], b, axis=0)
            self.rows = np.zeros((b, *one[4].shape))
            self.poly = np.zeros((b, *one[5].shape))
            self.away_static = np.zeros((b, self.robots, max(m, 1)), dtype=np.bool_)
            self.widths = (m, r)
        return self

    def static_rows(self, away_static: np.ndarray | None) -> np.ndarray:
        """(B, N, M) bool: the observation's ``away_static`` as it is, or the all-False table when
        it has none (ideal sensing)."""
        return self.away_static if away_static is None else away_static

    def episode_summary(self, b: int) -> dict[str, Any]:
        """:func:`summary` of episode b ({} before the first step or with the filter off)."""
        return summary(self.stats[b]) if self.widths is not None and self.enabled else {}


@njit(cache=True, nogil=True, error_model="numpy")
def episode_work(m: int, r: int, prm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One episode's work space (rows, poly) of :func:`guard` for table widths m and r (≥ 1)."""
    c = row_count(max(m, 1), max(r, 1), prm)
    return np.zeros((c, ROW_SIZE)), np.zeros((2, c + 1, 2))


#: obstacle points a per-robot agent keeps for the filter (nearest first when it senses more)
AGENT_POINTS = 64


class RobotTables:
    """The safety filter's tables for one robot run by itself (the agents of the ROS 2 nodes):
    fixed table widths (``AGENT_POINTS`` obstacle points, the other robots of the formation), so
    the filter's state keeps its layout from step to step.

    Args:
        prm: the filter's parameters for the robot's loop (``build_safety_params(scenario, timing)``).
        teammates: how many other robots it can sense (N − 1).
    """

    def __init__(self, prm: np.ndarray, teammates: int):
        self.prm = np.ascontiguousarray(prm, dtype=np.float64)
        self.enabled = bool(self.prm[S.ENABLED] > 0.5)
        self.m = AGENT_POINTS
        self.r = max(int(teammates), 1)
        self.reset()

    def reset(self) -> None:
        """Forget everything sensed (velocity estimates, previous command) and the counters."""
        (self.robots_vel, self.robots_vel_known, self.state, self.new_state, self.rows, self.poly,
         self.stats) = new_tables(1, self.m, self.r, self.prm)
        self.vel = np.full((1, 2), np.nan)
        self.away_static = np.zeros((1, self.m), dtype=np.bool_)

    def tables(
        self,
        away: np.ndarray,
        robots: np.ndarray,
        velocity: np.ndarray | None,
        robots_vel: np.ndarray | None = None,
        away_static: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[Any, ...]]:
        """(away (1, M, 2), n_away (1,), robots (1, R', 2), n_robots (1,), safety tuple) for the checked
        rows ``away`` (M0, 2) and ``robots`` (R0, 2), the measured own velocity (2,) or None and
        the teammates' broadcast velocities ``robots_vel`` (R0, 2) aligned with ``robots`` (NaN
        rows: none arrived; None: none at all; where none arrived the filter estimates it);
        ``away_static`` (M0,) bool marks the rows of ``away`` to take as static (a scan's cluster
        edges; None: none).

        The rows keep their order; beyond the widths only the nearest are kept (the law's terms
        then see the same nearest rows). With the filter off, call the law with the rows as given.
        """
        a = _nearest_rows(away, self.m)
        self.away_static[0] = False
        if away_static is not None:
            st = np.asarray(away_static, dtype=np.bool_).reshape(-1)
            if len(st) != len(away):
                raise ValueError(f"away_static must have one flag per away row ({len(away)}), got {len(st)}")
            st = st if len(away) <= self.m else st[_nearest_index(away, self.m)]
            self.away_static[0, : len(st)] = st
        keep = _nearest_index(robots, self.r)
        r = robots[keep]
        out_a = np.zeros((1, self.m, 2))
        out_a[0, : len(a)] = a
        out_r = np.zeros((1, self.r, 2))
        out_r[0, : len(r)] = r
        self.robots_vel[0] = 0.0
        self.robots_vel_known[0] = False
        if robots_vel is not None:
            w = np.asarray(robots_vel, dtype=np.float64).reshape(-1, 2)[keep]
            known = np.isfinite(w).all(axis=1)
            self.robots_vel[0, : len(w)] = np.where(known[:, None], w, 0.0)
            self.robots_vel_known[0, : len(w)] = known
        self.vel[0] = np.nan if velocity is None else velocity
        safety = (
            self.vel, self.robots_vel, self.robots_vel_known, self.state, self.new_state, self.rows,
            self.poly, self.prm, self.stats, self.away_static, NO_INDEX,
        )
        return out_a, np.array([len(a)], dtype=np.int64), out_r, np.array([len(r)], dtype=np.int64), safety

    def swap(self) -> None:
        """After the step: the filter's new state row becomes the current one."""
        self.state, self.new_state = self.new_state, self.state


def _nearest_index(x: np.ndarray, cap: int) -> np.ndarray:
    """The rows of x (M, 2) kept: all when M ≤ cap, else the cap rows of least norm, in their order."""
    if len(x) <= cap:
        return np.arange(len(x))
    return np.sort(np.argsort(np.hypot(x[:, 0], x[:, 1]), kind="stable")[:cap])


def _nearest_rows(x: np.ndarray, cap: int) -> np.ndarray:
    """x (M, 2) as it is when M ≤ cap, else its cap rows of least norm in their order."""
    return x if len(x) <= cap else x[_nearest_index(x, cap)]
