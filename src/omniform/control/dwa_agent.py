"""One robot's DWA controller (``controller.type: dwa``) as a small stateful object.

:class:`DWAAgent` is robot i's share of :class:`omniform.control.dwa_controller.DWAController`,
for backends that run robot by robot (the ROS 2 agent node). It calls the same compiled functions
with a batch of one robot — ``centroid_estimates``, ``formation_batch``, ``build_observation_fields``
(with the same :class:`~omniform.control.dwa_controller.ObstacleMemory`), ``locate_batch``,
``neighbour_mean``, ``choose_batch``, ``robot_push`` and ``combine`` — so N agents, each fed only its
own observation and its neighbours' broadcast DWA velocities, drive as the stepped engine does
(tests/control/test_dwa_agent.py: bit-identical trajectories on exp1, exp2 in ideal and lidar
sensing, exp3 with the planner).

Interface (for a backend):

* ``agent = DWAAgent(scenario, i)``; ``agent.neighbours`` is the row order of every per-neighbour
  array of the observation (the order of ``formation.graph.neighbour_table``, which is the order of
  the edges, not sorted as in ``ReactiveAgent``).
* every control step ``u = agent.step(obs, dt)`` with an
  :class:`~omniform.control.agent.AgentObservation` (``position``, ``rel``, ``rel_valid``, ``away``,
  ``robots`` and ``v_dwa_nbr``, all in world axes) → (2,) the world-frame velocity command u_i in m/s.
  ``dt`` may vary; a DWA decision is taken at the first step and then whenever the time since the
  last one comes nearest to ``controller.dwa.period`` (every ``round(period/dt)`` steps for a fixed
  dt, as in the stepped engine); in between u_i^dwa is held and only the formation term and the
  robot–robot push follow the observation.
* after each step broadcast ``agent.v_dwa`` (2,) to the graph neighbours; they pass it back in as
  their ``obs.v_dwa_nbr`` row for this robot (zeros until something arrived). It changes only at a
  decision. DWA has no ζ: ``agent.zeta`` is zeros (what the batch controller logs).
* ``agent.reset()`` forgets all state (heading, DWA velocity, obstacle memory, progress, path);
  a new goal is a new agent for the scenario with the new goal (as for ``ReactiveAgent``).
* status: ``agent.unreachable`` (the planner found no path: the robot keeps its last reference, a
  node should report it and stop), ``agent.no_admissible`` (decisions without an admissible sample),
  ``agent.goal_reached_reference``, ``agent.path`` (the current reference).

Reference path. Without ``planning.enabled``: straight lines from the start centroid through the goal
points. With it and ``sensing.mode: ideal``: the planner's path on the scenario's map (its static
obstacles), as ``DWAController`` plans it (the grid placed from the scenario's nominal
``robots.start``; the batch engine places it from the episode's drawn starts). With it and any
other sensing the batch controller merges every robot's obstacle points into one map per episode;
an agent has only its own, so it plans on the map of the points it sensed itself (binned into the
same planning grid, kept for the whole run), re-planned every ``planning.replan_period`` when a new
cell blocks the path, from its own centroid estimate and through the goal points its own progress
has not passed. This is a weaker map than the batch controller's (an obstacle only a teammate sees
is missing until this robot sees it): the local costmap still keeps the robot safe, but the path
may lead into a dead end a teammate already saw, and the robots' paths can differ (exp3-corridor
with lidar: 2 of 3 seeds against the batch's 3 of 3, docs/controller.md). The start centroid is
``start`` if given (the batch engine uses the episode's true start centroid), else the robot's own
centroid estimate at its first step.
"""

from __future__ import annotations

import numba
import numpy as np

from omniform.config import Scenario
from omniform.control import dwa as D  # noqa: N812
from omniform.control import params as P  # noqa: N812
from omniform.control.dwa_controller import (
    ObstacleMemory,
    centroid_estimates,
    combine,
    dwa_params,
    formation_batch,
    goal_progress,
    initial_reference,
    neighbour_mean,
    offset_sums,
    remaining_goals,
    robot_push,
)
from omniform.control.dwa_costmap import build_observation_fields, costmap_cells
from omniform.control.dwa_path import locate_batch, pad_paths, pad_stops, stop_lengths
from omniform.control.gains import LoopTiming, formation_gains
from omniform.control.params import build_params
from omniform.control.reactive.agent import rows as _rows
from omniform.control.reactive.agent import vec as _vec
from omniform.control.reference import cumulative_length
from omniform.core.types import RobotObservation as AgentObservation
from omniform.formation.graph import neighbour_table
from omniform.planning.planner import GlobalPlanner
from omniform.planning.scenario import goal_points, make_planner, warn_unreachable
from omniform.world.world import World


class DWAAgent:
    """Robot ``robot`` of ``scenario`` running DWA (eq. 3.12–3.14) from local information only.

    Args:
        scenario: a validated scenario (formation, graph, goal, ``controller.dwa``, actuator limits).
        robot: the robot's index i.
        start: (2,) where the centroid reference starts (m); default the robot's own centroid
            estimate at its first step.
        timing: the loop the robot closes, for its effective formation gain (``control.gains``);
            default the simulators'.

    Attributes:
        neighbours: graph neighbours j of i, the row order of ``rel``, ``rel_valid``, ``v_dwa_nbr``.
        v_dwa: (2,) the last DWA velocity u_i^dwa (world frame, m/s), to broadcast to the neighbours.
        omega_dwa: the last DWA turn rate of the virtual centroid heading (rad/s); theta: that heading.
        centroid: (2,) the robot's centroid estimate ĉ_i at the last step.
        ref_s: progress along the scenario's goal polyline (m); zeta: (2,) zeros (DWA has no ζ).
        unreachable: True once the planner found no path; decisions: DWA decisions taken;
            no_admissible: those without an admissible sample; replans: plans made.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: int,
        start: np.ndarray | None = None,
        timing: LoopTiming | None = None,
    ) -> None:
        s = scenario
        n = s.n_robots
        if not 0 <= robot < n:
            raise ValueError(f"robot index {robot} is out of range for {n} robots (0..{n - 1})")
        if s.controller.type != "dwa":
            raise ValueError(f"DWAAgent needs controller.type: dwa, got {s.controller.type}")
        self.scenario = s
        self.robot = robot
        self.n = n
        desired = np.asarray(s.formation.positions, dtype=np.float64)
        nbr, nbr_w, nbr_cnt = neighbour_table(n, s.formation.edge_array(), s.formation.weight_array())
        k = int(nbr_cnt[robot])
        self.k = k
        self.neighbours: tuple[int, ...] = tuple(int(j) for j in nbr[robot, :k])
        kp = max(k, 1)
        # robot i's rows of the batch tables, as a batch of one
        self._cnt = np.array([k], dtype=np.int64)
        self._w = np.ascontiguousarray(nbr_w[robot : robot + 1, :kp])
        self._desired_rel = np.zeros((1, kp, 2))
        for a in range(k):
            self._desired_rel[0, a] = desired[nbr[robot, a]] - desired[robot]
        self._offsets = np.ascontiguousarray(offset_sums(desired)[robot : robot + 1])
        d = s.controller.dwa
        self.cfg = d
        self._params = build_params(s)
        self._dt = float(self._params[P.DT])
        self._c_f = float(formation_gains(s, timing)[robot])
        self._c_alpha = float(self._params[P.C_ALPHA])
        self._radius = float(self._params[P.RADIUS])
        self._robot_safe = float(self._params[P.ROBOT_SAFE])
        self._max_speed = float(s.actuator.max_speed)
        self._period = float(d.period)
        self._res = float(d.costmap_resolution)
        self._lines = d.obstacle_model == "lines"
        self._reach = float(d.max_speed or s.actuator.max_speed) * d.horizon * d.dt
        self.planning = bool(s.planning.enabled)
        self._observed_map = self.planning and s.sensing.mode != "ideal"
        self._prm = dwa_params(s, self.planning)
        self._world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
        self._goal_path = goal_points(s)
        self._goal_cum = cumulative_length(self._goal_path)
        self._start_arg = None if start is None else _vec(start, (2,), "start").copy()
        m = costmap_cells(float(d.costmap_size), self._res)
        self._fields = np.zeros((1, m, m))
        self._origins = np.zeros((1, 2))
        self._occ = np.zeros((1, m, m), dtype=np.bool_)
        self._sq = np.zeros((1, m, m))
        self._active = np.ones(1, dtype=np.bool_)
        self._episode = np.zeros(1, dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Forget all controller state; the reference is rebuilt (re-planned) at the next step."""
        self.theta = 0.0
        self.omega_dwa = 0.0
        self.v_dwa = np.zeros(2)
        self.centroid = np.zeros(2)
        self.zeta = np.zeros(2)
        self.ref_s = 0.0
        self.unreachable = False
        self.no_admissible = 0
        self.decisions = 0
        self.replans = 0
        self._memory = ObstacleMemory(1, self.cfg, self._max_speed)
        self._planner: GlobalPlanner | None = None
        self._paths = np.zeros((1, 1, 2))
        self._cums = np.zeros((1, 1))
        self._counts = np.ones(1, dtype=np.int64)
        self._stops, self._n_stops = pad_stops([np.zeros(0)])
        self._s_path = np.zeros(1)
        self._window = np.zeros((1, 3), dtype=np.int64)
        self._targets = np.zeros((1, 2))
        self._t = 0.0
        self._since = 0.0
        self._next_replan = 0.0
        self._first = True

    @property
    def path(self) -> np.ndarray:
        """(P, 2) the current reference path of the centroid (m); empty before the first step."""
        return np.zeros((0, 2)) if self._first else self._paths[0, : self._counts[0]].copy()

    @property
    def reference(self) -> np.ndarray:
        """(2,) the heading target of the last decision (a point ``lookahead`` ahead on the path)."""
        return self._targets[0].copy()

    @property
    def estimate(self) -> np.ndarray:
        """(2,) the centroid estimate ĉ_i of the last step (the name ``ReactiveAgent`` uses)."""
        return self.centroid

    @property
    def c_f(self) -> float:
        """The formation gain this robot uses (1/s)."""
        return self._c_f

    @property
    def goal_reached_reference(self) -> bool:
        """True once the robot's progress has reached the end of the scenario's goal polyline."""
        return bool(self.ref_s >= self._goal_cum[-1] - 1e-9)

    def step(self, obs: AgentObservation, dt: float | None = None) -> np.ndarray:
        """The command u_i = u_i^f + u_push + s·u_i^dwa (2,) in m/s, world frame, for this observation.

        Args:
            obs: the robot's observation; ``v_dwa_nbr`` (K, 2) are the neighbours' last broadcast
                ``v_dwa`` (zeros if None), averaged over the neighbours it sees (``rel_valid``).
            dt: time since the previous step (s); default the scenario's ``sim.dt``.

        Raises:
            ValueError: arrays of the wrong shape or non-finite values, or a bad ``dt``.
        """
        # one robot: a parallel region's launch would cost more than the work (several ms a call on a
        # loaded 2-core machine against 0.3 ms for the whole step on one thread)
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return self._step(obs, dt)
        finally:
            numba.set_num_threads(threads)

    def _step(self, obs: AgentObservation, dt: float | None) -> np.ndarray:
        if dt is None:
            dt = self._dt
        elif not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        k, kp = self.k, max(self.k, 1)
        pos = _vec(obs.position, (2,), "position")
        rel = np.zeros((1, 1, kp, 2))
        rel[0, 0, :k] = _vec(obs.rel, (k, 2), "rel")
        valid = np.zeros((1, 1, kp), dtype=np.bool_)
        if obs.rel_valid is None:
            valid[0, 0, :k] = True
        else:
            rv = np.asarray(obs.rel_valid, dtype=bool)
            if rv.shape != (k,):
                raise ValueError(f"rel_valid must have shape ({k},), got {rv.shape}")
            valid[0, 0, :k] = rv
        away = _rows(obs.away, "away")
        robots = _rows(obs.robots, "robots")
        v_nbr = np.zeros((1, 1, kp, 2))
        if obs.v_dwa_nbr is not None:
            v_nbr[0, 0, :k] = _vec(obs.v_dwa_nbr, (k, 2), "v_dwa_nbr")

        cen = np.zeros((1, 1, 2))
        p1 = np.ascontiguousarray(pos.reshape(1, 1, 2))
        centroid_estimates(p1, rel, valid, self._cnt, self._desired_rel, self._offsets, self.n, cen)
        self.centroid = cen[0, 0].copy()
        uf = np.zeros((1, 1, 2))
        formation_batch(rel, valid, self._desired_rel, self._w, self._cnt, self._c_f, self._active, uf)
        if self._first:
            self._start_reference(cen[0, 0])
        if self._observed_map:
            self._replan(pos, away)
        if self._first or self._since + 0.5 * dt >= self._period:
            self._decide(pos, away, cen.reshape(1, 2), v_nbr, valid)
            self._since = 0.0
        ur = np.zeros((1, 1, 2))
        r = max(len(robots), 1)
        rob = np.zeros((1, 1, r, 2))
        rob[0, 0, : len(robots)] = robots
        rc = np.array([[len(robots)]], dtype=np.int64)
        robot_push(rob, rc, self._radius, self._robot_safe, self._c_alpha, self._active, ur)
        uf += ur
        u = np.zeros((1, 1, 2))
        combine(uf, self.v_dwa.reshape(1, 1, 2), self._max_speed, self._active, u)
        self._first = False
        self._since += dt
        self._t += dt
        return u[0, 0].copy()

    # -- internals ------------------------------------------------------------------------------

    def _start_reference(self, centroid: np.ndarray) -> None:
        """The first reference, from ``start`` or the first centroid estimate (``DWAController``'s)."""
        s = self.scenario
        start = centroid.copy() if self._start_arg is None else self._start_arg
        if self.planning:
            starts = np.vstack([np.asarray(s.robots.start, dtype=np.float64), start[None]])
            self._planner = make_planner(s, self._world, starts, self._observed_map)
        points, reachable = initial_reference(s, self._planner, start, None)
        self.unreachable = not reachable
        self.replans = 1 if self.planning else 0
        self._set_path(points, self._goal_path)

    def _set_path(self, points: np.ndarray, goals: np.ndarray) -> None:
        """The new reference ``points`` (P, 2), planned through ``goals`` (W, 2) (its stops)."""
        p = np.asarray(points, dtype=np.float64)
        self._paths, self._cums, self._counts = pad_paths([p])
        self._stops, self._n_stops = pad_stops([stop_lengths(p, goals)])
        self._s_path[:] = 0.0

    def _replan(self, pos: np.ndarray, away: np.ndarray) -> None:
        """Planning on the robot's own map: add its points, re-plan every ``replan_period`` if needed."""
        pl = self._planner
        assert pl is not None
        pl.observe(pos[None, :] - away)
        if self._t < self._next_replan - 1e-9:
            return
        self._next_replan = self._t + float(self.scenario.planning.replan_period)
        if not pl.needs_replan():
            return
        start = self.centroid.copy()
        goals = remaining_goals(self.scenario, self._goal_cum, self.ref_s)
        path = pl.plan(start, goals)
        self.replans += 1
        if path is None:
            warn_unreachable(self.scenario, start)
            self.unreachable = True
            return
        self._set_path(path.points, goals)

    def _decide(
        self, pos: np.ndarray, away: np.ndarray, cen: np.ndarray, v_nbr: np.ndarray, valid: np.ndarray
    ) -> None:
        """One DWA decision: memory, costmap, path window, agreement, the chosen sample."""
        if len(self._goal_cum) >= 2:
            x, y = float(cen[0, 0]), float(cen[0, 1])
            tol = float(self.scenario.goal.tolerance)
            self.ref_s = goal_progress(self._goal_path, self._goal_cum, x, y, self.ref_s, tol)
        mem = self._memory
        width = max(len(away), mem.q.shape[2], 1)
        a = np.zeros((1, width, 2))
        a[0, : len(away)] = away
        mem.remember(pos.reshape(1, 2), a, np.array([len(away)], dtype=np.int64), self._active)
        build_observation_fields(
            mem.q,
            mem.normal,
            mem.shift,
            mem.count,
            cen,
            self._lines,
            self._res,
            self._active,
            self._origins,
            self._fields,
            self._occ,
            self._sq,
        )
        locate_batch(
            self._paths,
            self._cums,
            self._counts,
            self._episode,
            cen,
            self._active,
            2.0,
            float(self.cfg.lookahead),
            self._reach,
            self._stops,
            self._n_stops,
            float(self.scenario.goal.tolerance),
            self._s_path,
            self._window,
            self._targets,
        )
        agree = np.zeros((1, 1, 2))
        neighbour_mean(v_nbr, self.v_dwa.reshape(1, 1, 2), valid, self._cnt, agree)
        theta = np.array([self.theta])
        v0 = self.v_dwa.reshape(1, 2).copy()
        w0 = np.array([self.omega_dwa])
        out_v = v0.copy()
        out_w = w0.copy()
        ok = np.ones(1, dtype=np.bool_)
        D.choose_batch(
            self._fields,
            self._origins,
            self._res,
            cen,
            theta,
            v0,
            w0,
            agree.reshape(1, 2),
            self._paths,
            self._cums,
            self._episode,
            self._window,
            self._targets,
            self._active,
            self._prm,
            out_v,
            out_w,
            ok,
        )
        self.v_dwa = out_v[0].copy()
        self.omega_dwa = float(out_w[0])
        self.theta += self.omega_dwa * self._period
        self.decisions += 1
        if not ok[0]:
            self.no_admissible += 1
