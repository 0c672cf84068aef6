"""``controller.type: dwa`` for the stepped engine: every robot of every episode through the DWA's
one per-robot step (:func:`omniform.control.dwa.step.robot_step`), plus the planner around it.

What the batch part adds to the step: the tables of a batch (one reference path per episode, each
robot's obstacle memory and costmap work space), the gathering of each robot's graph neighbours'
broadcast DWA velocities, and the global planner in Python (:mod:`.reference`): one plan per
episode from the episode's true start centroid, and with lidar sensing one map per episode merged
from every robot's obstacle points, re-planned every ``planning.replan_period`` from the mean of the
robots' centroid estimates. The compiled driver runs the (episode, robot) pairs in parallel: a
decision costs about a millisecond, so even one episode of four robots keeps two cores busy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from omniform.comms import channel as CH  # noqa: N812
from omniform.comms import team as T  # noqa: N812
from omniform.comms.plan import episode_summary
from omniform.control import params as P  # noqa: N812
from omniform.control.dwa import step as S  # noqa: N812
from omniform.control.dwa.costmap import costmap_cells
from omniform.control.dwa.memory import ObstacleMemory, memory_frames
from omniform.control.dwa.params import N_ROBOTS, dwa_params
from omniform.control.dwa.reference import PathTable, initial_reference, remaining_goals
from omniform.control.safety import guard as G  # noqa: N812
from omniform.control.safety import params as SP  # noqa: N812
from omniform.core.types import ST_UNREACHABLE, Observation, Odometry, Setup
from omniform.planning.engage import resolve_planning
from omniform.planning.planner import PlannedPath
from omniform.planning.scenario import goal_points, make_planner, planning_frame, warn_unreachable

MSG_FIELDS = 2  # what a robot broadcasts each step: its last DWA velocity


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def step_batch(
    odom: np.ndarray, obs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    graph: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    refs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], goal_path: np.ndarray,
    goal_cum: np.ndarray, active: np.ndarray, state: np.ndarray, new_state: np.ndarray,
    memory: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    work: tuple[np.ndarray, np.ndarray, np.ndarray], dt: float, prm: np.ndarray, dwa: np.ndarray,
    u: np.ndarray, no_admissible: np.ndarray, vel: np.ndarray,
    s_tables: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], sprm: np.ndarray,
    step: int, links: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], chan: tuple[np.ndarray, ...],
    team: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """:func:`~omniform.control.dwa.step.robot_step` for every robot of every running episode.

    Args:
        odom: (B, N, 2) each robot's own position.
        obs: the observation (rel, rel_valid, away, away_count, robots, robots_count;
            ``core.types.Observation``).
        graph: (nbr, nbr_w, nbr_cnt, desired_rel, offsets, c_f): the neighbour table, p*_j − p*_i,
            Σ_j (p*_j − p*_i) and the effective formation gains (N,).
        refs: (paths (B, P, 2), cums (B, P), counts (B,), stops (B, Q), n_stops (B,)): each episode's
            reference (:class:`~omniform.control.dwa.reference.PathTable`).
        goal_path, goal_cum: the scenario's goal polyline and its arc lengths.
        active: (B,) bool.
        state: (B, N, STATE_SIZE) updated in place (``new_state`` is work space of the same shape).
        memory: the rings (B, N, F, M, ...) of :class:`~omniform.control.dwa.memory.ObstacleMemory`;
            work: (field, occ, sq) each (B, N, H, H).
        dt: the step (s); prm, dwa: the parameter vectors; u: (B, N, 2) output commands;
        no_admissible: (B,) decisions at which some robot had no admissible sample, counted on.
        vel: (B, N, 2) the robots' measured own velocities (odometry, m/s).
        s_tables: the safety filter's (robots_vel, robots_vel_known, state, new_state, stats,
            away_static), each
            (B, ...) (``control.safety.guard.BatchTables``; state updated in place); sprm: its
            parameters.
        step: the control step; links: (cprm, fail_step, edge_tag, seeds (B,)) of ``comms``; chan,
            team: the episodes' link and team tables (``comms.team.batch_tables``), used with comms
            on only: every robot then broadcasts its DWA velocity over the links and steps on what
            it holds of each (a link that does not count is an unseen neighbour).
    """
    rel, valid, away, n_away, robots, n_robots = obs
    nbr, nbr_w, nbr_cnt, desired_rel, offsets, c_f = graph
    linked = links[0][CH.C_ON] > 0.5
    if linked:
        valid = valid.copy()
        _exchange_batch(step, links, nbr, nbr_cnt, active, state, chan, team, valid)
    paths, cums, counts, stops, n_stops = refs
    q, normal, shift, count = memory
    field, occ, sq = work
    s_vel, s_known, s_state, s_next, s_stats, s_static = s_tables
    b_n, n = odom.shape[0], odom.shape[1]
    kmax = max(nbr.shape[1], 1)
    for r in prange(b_n * n):
        b = r // n
        i = r % n
        if not active[b]:
            continue
        # what robot i received: its graph neighbours' DWA velocities of their last decision
        v_nbr = np.zeros((kmax, 2))
        for k in range(nbr_cnt[i]):
            if linked:
                v_nbr[k, 0] = chan[3][b, i, k, 0]
                v_nbr[k, 1] = chan[3][b, i, k, 1]
            else:
                v_nbr[k, 0] = state[b, nbr[i, k], S.V_X]
                v_nbr[k, 1] = state[b, nbr[i, k], S.V_Y]
        s_rows, s_poly = G.episode_work(away.shape[2], robots.shape[2], sprm)
        safety = (vel[b], s_vel[b], s_known[b], s_state[b], s_next[b], s_rows, s_poly, sprm, s_stats[b],
                  s_static[b], nbr)
        u[b, i, 0], u[b, i, 1] = S.robot_step(
            i, odom[b], rel[b], valid[b], away[b], n_away[b], robots[b], n_robots[b], v_nbr, nbr_w, nbr_cnt,
            desired_rel, offsets, c_f, (paths[b], cums[b], counts[b], stops[b], n_stops[b]), goal_path,
            goal_cum, state[b], new_state[b], (q[b], normal[b], shift[b], count[b]),
            (field[b], occ[b], sq[b]), np.empty(kmax), np.empty((max(robots.shape[2], 1), 2)), dt, prm, dwa,
            safety,
        )
    _commit_batch(active, state, new_state, s_state, s_next, sprm, no_admissible)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _commit_batch(
    active: np.ndarray, state: np.ndarray, new_state: np.ndarray, s_state: np.ndarray, s_next: np.ndarray,
    sprm: np.ndarray, no_admissible: np.ndarray,
) -> None:
    """After every robot stepped: the new state rows (the law's and, with the filter on, the
    filter's) become the current ones; an episode where some robot decided with no admissible
    sample counts one more in ``no_admissible`` (B,)."""
    for b in prange(state.shape[0]):
        if not active[b]:
            continue
        bad = False
        for i in range(state.shape[1]):
            for a in range(S.STATE_SIZE):
                state[b, i, a] = new_state[b, i, a]
            if sprm[SP.ENABLED] > 0.5:  # the filter ran: its new rows become the current ones
                for a in range(s_state.shape[2]):
                    s_state[b, i, a] = s_next[b, i, a]
            bad = bad or (state[b, i, S.DECIDED] > 0.5 and state[b, i, S.OK] < 0.5)
        if bad:
            no_admissible[b] += 1


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _exchange_batch(
    step: int, links: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], nbr: np.ndarray,
    nbr_cnt: np.ndarray, active: np.ndarray, state: np.ndarray, chan: tuple[np.ndarray, ...],
    team: tuple[np.ndarray, np.ndarray, np.ndarray], valid: np.ndarray,
) -> None:
    """Every running episode's robots broadcast their last DWA velocity (state (B, N, ·)) over the
    links (``comms.team.exchange``); ``valid`` (B, N, K) loses the links that do not count."""
    cprm, fail_step, edge_tag, seeds = links
    n = state.shape[1]
    for b in prange(state.shape[0]):
        if not active[b]:
            continue
        msgs = np.zeros((n, MSG_FIELDS))
        for j in range(n):
            msgs[j, 0] = state[b, j, S.V_X]
            msgs[j, 1] = state[b, j, S.V_Y]
        ch = (chan[0][b], chan[1][b], chan[2][b], chan[3][b], chan[4][b], chan[5][b], chan[6][b])
        tm = (team[0][b], team[1][b], team[2][b])
        T.exchange(step, msgs, nbr, nbr_cnt, edge_tag, fail_step, ch, tm, cprm, seeds[b])
        for i in range(n):
            for k in range(nbr_cnt[i]):
                valid[b, i, k] = valid[b, i, k] and T.link_view(step, i, k, ch, tm[0], cprm)


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def estimates_batch(
    odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray,
    offsets: np.ndarray, n: float, out: np.ndarray,
) -> None:
    """(B, N, 2) every robot's centroid estimate (:func:`~omniform.control.dwa.step.centroid_estimate`),
    for the planner, which re-plans from the robots' mean estimate before they step."""
    for b in prange(odom.shape[0]):
        for i in range(odom.shape[1]):
            out[b, i, 0], out[b, i, 1] = S.centroid_estimate(
                i, odom[b], rel[b], valid[b], nbr_cnt, desired_rel, offsets, n
            )


class DWAController:
    """The DWA of every robot of every episode (``core.parts.Controller``).

    Attributes:
        state: (B, N, STATE_SIZE) every robot's state row (``control.dwa.step``).
        ref_s: (B, N) each robot's progress along the scenario's goal polyline (a view of
            ``state``, which the scorer reads); zeta: (B, N, 2) zeros (DWA has no ζ).
        refs: the episodes' reference paths (:class:`~omniform.control.dwa.reference.PathTable`).
    """

    def __init__(self, setup: Setup) -> None:
        s, _ = resolve_planning(setup.scenario)
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        d = s.controller.dwa
        self.scenario = s
        self.compiled = c
        self.b, self.n = b, n
        self.state = S.initial_state((b, n))
        self._work = np.zeros_like(self.state)
        self.ref_s = self.state[..., S.REF_S]
        self.zeta = np.zeros((b, n, 2))
        self.abort = np.zeros(b, dtype=np.int64)
        self.omega = np.zeros((b, n))
        self.u = np.zeros((b, n, 2))
        self.no_admissible = np.zeros(b, dtype=np.int64)
        self.centroids = np.zeros((b, n, 2))
        self.safety = G.BatchTables(c.safety, b, n)
        m = costmap_cells(float(d.costmap_size), float(d.costmap_resolution))
        # each robot's costmap and its work space: field (m), occupancy, squared distances
        self.costmaps = (
            np.zeros((b, n, m, m)),
            np.zeros((b, n, m, m), dtype=np.bool_),
            np.zeros((b, n, m, m)),
        )
        self.memory = ObstacleMemory((b, n), memory_frames(d))
        self.offsets = S.offset_sums(c.desired)
        self.graph = (c.nbr, c.nbr_w, c.nbr_cnt, c.desired_rel, self.offsets, c.c_f)
        self.planning = bool(s.planning.enabled)
        self.observed_map = self.planning and s.sensing.mode != "ideal"
        self.prm = c.params
        self.dwa = dwa_params(s, self.planning)
        self.planners: list[Any] = []
        self.next_replan = np.zeros(b)
        self.replans = np.zeros(b, dtype=np.int64)
        self.refs = PathTable(self._initial_paths(setup), goal_points(s))
        lk = c.links
        self.links = (lk.params, lk.fail_step, lk.edge_tag, np.asarray(setup.seeds, dtype=np.int64))
        self.chan, self.team = T.batch_tables(b, c.nbr_w, MSG_FIELDS, lk.params)

    def _initial_paths(self, setup: Setup) -> list[np.ndarray]:
        """Each episode's first reference from its true start centroid (planners made here)."""
        s = self.scenario
        world = self.compiled.world
        starts = setup.starts.mean(axis=1)
        if not self.planning:
            return [initial_reference(s, None, starts[e])[0] for e in range(self.b)]
        # the planning grid around the nominal start (the scenario's), or, for an episode whose start
        # lies outside it, around its own: an episode's plan depends on nothing else in the batch
        nominal = np.asarray(s.robots.start, dtype=np.float64)
        frame = planning_frame(s, world, nominal)
        shared = None if self.observed_map else make_planner(s, world, nominal, False)
        paths = []
        for e in range(self.b):
            inside = all(frame.contains(frame.cell_of(q)) for q in setup.starts[e])
            around = nominal if inside else setup.starts[e]
            own = shared is None or not inside
            pl = make_planner(s, world, around, self.observed_map) if own else shared
            self.planners.append(pl)
            points, reachable = initial_reference(s, pl, starts[e], e)
            if not reachable:
                self.abort[e] = ST_UNREACHABLE
            self.replans[e] = 1
            paths.append(points)
        return paths

    def _replan(self, step: int, odom: Odometry, obs: Observation, active: np.ndarray) -> None:
        """Planning in lidar mode: each episode's map grows from what its robots sense; every
        ``replan_period`` a plan from the robots' mean centroid estimate if the map blocks the path."""
        t = step * float(self.prm[P.DT])
        for e in np.nonzero(active)[0]:
            pl = self.planners[e]
            cnt = obs.away_count[e]
            pts = [odom.position[e, i] - obs.away[e, i, : cnt[i]] for i in range(self.n)]
            pl.observe(np.concatenate(pts))
            if t < self.next_replan[e]:
                continue
            self.next_replan[e] = t + float(self.scenario.planning.replan_period)
            if not pl.needs_replan():
                continue
            start = self.centroids[e].mean(axis=0)
            # the goal points not yet passed by the episode's slowest robot
            goals = remaining_goals(self.scenario, self.compiled.ref_cum, float(self.ref_s[e].min()))
            path: PlannedPath | None = pl.plan(start, goals)
            self.replans[e] += 1
            if path is None:
                warn_unreachable(self.scenario, start, int(e))
                self.abort[e] = ST_UNREACHABLE
                continue
            self.refs.set(int(e), path.points, goals)
            # the progress along the new path starts again, for this episode's robots only
            self.state[e, :, S.S_PATH] = 0.0

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        c = self.compiled
        if self.observed_map:
            estimates_batch(
                odom.position, obs.rel, obs.rel_valid, c.nbr_cnt, c.desired_rel, self.offsets,
                self.dwa[N_ROBOTS], self.centroids,
            )
            self._replan(step, odom, obs, active)
        mem = self.memory
        mem.fit(obs.away.shape[2])
        sf = self.safety.for_widths(obs.away.shape[2], obs.robots.shape[2])
        r = self.refs
        step_batch(
            odom.position, (obs.rel, obs.rel_valid, obs.away, obs.away_count, obs.robots, obs.robots_count),
            self.graph, (r.paths, r.cums, r.counts, r.stops, r.n_stops), c.ref_path, c.ref_cum, active,
            self.state, self._work, (mem.q, mem.normal, mem.shift, mem.count), self.costmaps,
            float(self.prm[P.DT]), self.prm, self.dwa, self.u, self.no_admissible, odom.velocity,
            (sf.robots_vel, sf.robots_vel_known, sf.state, sf.new_state, sf.stats,
             sf.static_rows(obs.away_static)), sf.prm,
            step, self.links, self.chan, self.team,
        )
        return self.u, self.omega

    def take_over(self, b: int, path: np.ndarray, cum: np.ndarray) -> None:
        """Episode b's reference becomes ``path`` (M, 2) (arc lengths ``cum``, which the path table
        recomputes): the planner took over a stalled team (``planning.takeover``). As after one of
        the DWA's own re-plans, its stops are the goal points the episode's slowest robot has not
        passed, and every robot's progress along it starts again."""
        goals = remaining_goals(self.scenario, self.compiled.ref_cum, float(self.ref_s[b].min()))
        self.refs.set(int(b), np.asarray(path, dtype=np.float64), goals)
        self.state[b, :, S.S_PATH] = 0.0

    def planned_path(self, b: int) -> np.ndarray:
        """(P, 2) episode b's current reference path for the centroid (the last plan) in m."""
        return self.refs.path(b)

    def episode_extras(self, b: int) -> dict[str, Any]:
        out: dict[str, Any] = {
            "dwa_decisions_without_admissible_sample": int(self.no_admissible[b]),
            **self.safety.episode_summary(b),
            **episode_summary(self.compiled.links, T.batch_summary(self.chan, self.team, b)),
        }
        if self.planning:
            out["planned_path_length"] = self.refs.length(b)
            out["replans"] = int(self.replans[b])
        return out
