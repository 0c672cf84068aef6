"""One robot's DWA (``controller.type: dwa``) as a small stateful object (``core.parts.RobotLaw``), for
backends that run robot by robot (the ROS 2 agent): a thin adapter over the law's one per-robot
step, :func:`omniform.control.dwa.step.robot_step`, with the robot's state row, obstacle memory and
costmap held here as tables of one robot. N agents, each fed only its own observation and its
neighbours' broadcast DWA velocities, drive as the stepped engine does (bit for bit,
tests/control/test_dwa_agent.py).

What the agent adds to the step: input checks, and its own reference path (:mod:`.reference`).
Without ``planning.enabled``: straight lines from the start centroid through the goal points. With
it and ``sensing.mode: ideal``: the planner's path on the scenario's map (its static obstacles), as
the batch part plans it (the grid placed from the scenario's nominal ``robots.start``; the batch
part places it from the episode's drawn starts). With it and any other sensing the batch part
merges every robot's obstacle points into one map per episode; an agent has only its own, so it
plans on the map of the points it sensed itself (binned into the same planning grid, kept for the
whole run), re-planned every ``planning.replan_period`` when a new cell blocks the path, from its
own centroid estimate and through the goal points its own progress has not passed. That map is
weaker (an obstacle only a teammate sees is missing until this robot sees it): the local costmap
still keeps the robot safe, but the path may lead into a dead end a teammate already saw
(docs/controller.md). The start centroid is ``start`` if given (the batch part uses the episode's
true start centroid), else the robot's own centroid estimate at its first step.

Broadcast ``agent.v_dwa`` (2,) to the graph neighbours after each step; they pass it back as their
``obs.v_dwa_nbr`` row for this robot (zeros until something arrived). It changes only at a decision.
"""

from __future__ import annotations

import numpy as np

from omniform.config import Scenario
from omniform.control.dwa import step as S  # noqa: N812
from omniform.control.dwa.costmap import costmap_cells
from omniform.control.dwa.memory import ObstacleMemory, memory_frames
from omniform.control.dwa.params import N_ROBOTS, dwa_params
from omniform.control.dwa.reference import PathTable, initial_reference, remaining_goals
from omniform.control.gains import LoopTiming, formation_gains
from omniform.control.params import build_params
from omniform.control.reactive.agent import mate_velocities, pad, rows, vec
from omniform.control.reference import cumulative_length
from omniform.control.safety.guard import RobotTables
from omniform.control.safety.params import build_safety_params
from omniform.core.types import RobotObservation
from omniform.formation.graph import neighbour_table
from omniform.planning.engage import resolve_planning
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
        neighbours: graph neighbours j of i in the order of ``formation.graph.neighbour_table`` (edge
            order, not sorted), the row order of ``rel``, ``rel_valid``, ``v_dwa_nbr``.
        c_f: the robot's effective formation gain (1/s).
        zeta: (2,) zeros (DWA has no ζ); unreachable: True once the planner found no path (the robot
            keeps its last reference; a node should report it and stop); replans: plans made.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: int,
        start: np.ndarray | None = None,
        timing: LoopTiming | None = None,
    ) -> None:
        s, _ = resolve_planning(scenario)
        n = s.n_robots
        if not 0 <= robot < n:
            raise ValueError(f"robot index {robot} is out of range for {n} robots (0..{n - 1})")
        if s.controller.type != "dwa":
            raise ValueError(f"DWAAgent needs controller.type: dwa, got {s.controller.type}")
        self.scenario = s
        self.robot = robot
        desired = np.asarray(s.formation.positions, dtype=np.float64)
        nbr, nbr_w, nbr_cnt = neighbour_table(n, s.formation.edge_array(), s.formation.weight_array())
        k = int(nbr_cnt[robot])
        self._k = k
        self.neighbours: tuple[int, ...] = tuple(int(j) for j in nbr[robot, :k])
        kp = max(k, 1)
        # robot i's rows of the law's tables, as tables of one robot
        self._cnt = np.array([k], dtype=np.int64)
        self._w = np.ascontiguousarray(nbr_w[robot : robot + 1, :kp], dtype=np.float64)
        self._desired_rel = np.zeros((1, kp, 2))
        for a in range(k):
            self._desired_rel[0, a] = desired[nbr[robot, a]] - desired[robot]
        self._offsets = np.ascontiguousarray(S.offset_sums(desired)[robot : robot + 1])
        self.c_f = float(formation_gains(s, timing)[robot])
        self._c_f = np.array([self.c_f])
        self._prm = build_params(s)
        self.safety = RobotTables(build_safety_params(s, timing), n - 1)
        self.planning = bool(s.planning.enabled)
        self._observed_map = self.planning and s.sensing.mode != "ideal"
        self._dwa = dwa_params(s, self.planning)
        self._world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
        self._goal_path = goal_points(s)
        self._goal_cum = cumulative_length(self._goal_path)
        self._start_arg = None if start is None else vec(start, (2,), "start").copy()
        m = costmap_cells(float(s.controller.dwa.costmap_size), float(s.controller.dwa.costmap_resolution))
        self._work = (np.zeros((1, m, m)), np.zeros((1, m, m), dtype=np.bool_), np.zeros((1, m, m)))
        self._wbuf = np.zeros(kp)
        self.reset()

    def reset(self) -> None:
        """Forget all controller state (heading, DWA velocity, obstacle memory, progress, path); the
        reference is rebuilt (re-planned) at the next step."""
        self._state = S.initial_state(1)
        self._next = S.initial_state(1)
        self.safety.reset()
        self._memory = ObstacleMemory((1,), memory_frames(self.scenario.controller.dwa))
        self._planner: GlobalPlanner | None = None
        self._refs: PathTable | None = None
        self.unreachable = False
        self.replans = 0
        self._t = 0.0
        self._next_replan = 0.0
        self.zeta = np.zeros(2)
        self.centroid = np.zeros(2)

    def _get(self, field: int) -> float:
        return float(self._state[0, field])

    @property
    def v_dwa(self) -> np.ndarray:
        """(2,) the last DWA velocity u_i^dwa (world frame, m/s), to broadcast to the neighbours."""
        return self._state[0, S.V_X : S.V_Y + 1].copy()

    @property
    def theta(self) -> float:
        """The virtual centroid heading (rad)."""
        return self._get(S.THETA)

    @property
    def ref_s(self) -> float:
        """Progress along the scenario's goal polyline (m)."""
        return self._get(S.REF_S)

    @property
    def decisions(self) -> int:
        """DWA decisions taken."""
        return int(self._get(S.DECISIONS))

    @property
    def no_admissible(self) -> int:
        """Decisions without an admissible sample."""
        return int(self._get(S.NO_ADMISSIBLE))

    @property
    def estimate(self) -> np.ndarray:
        """(2,) the centroid estimate ĉ_i of the last step (m; the name ``ReactiveAgent`` uses)."""
        return self.centroid

    @property
    def path(self) -> np.ndarray:
        """(P, 2) the current reference path of the centroid (m); empty before the first step."""
        return np.zeros((0, 2)) if self._refs is None else self._refs.path(0)

    @property
    def reference(self) -> np.ndarray:
        """(2,) the heading target of the last decision (a point ``lookahead`` ahead on the path)."""
        return self._state[0, S.TARGET_X : S.TARGET_Y + 1].copy()

    @property
    def goal_reached_reference(self) -> bool:
        """True once the robot's progress has reached the end of the scenario's goal polyline."""
        return bool(self.ref_s >= self._goal_cum[-1] - 1e-9)

    def step(self, obs: RobotObservation, dt: float | None = None) -> np.ndarray:
        """The command u_i = u_i^f + u_push + s·u_i^dwa (2,) in m/s, world frame, for this observation.

        Args:
            obs: the robot's observation; ``v_dwa_nbr`` (K, 2) are the neighbours' last broadcast
                ``v_dwa`` (zeros if None), averaged over the neighbours it sees (``rel_valid``).
            dt: time since the previous step (s); default the scenario's ``sim.dt``.

        Raises:
            ValueError: arrays of the wrong shape or non-finite values, or a bad ``dt``; the state
                is left as it was.
        """
        if dt is None:
            dt = float(self.scenario.sim.dt)
        elif not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        k, kp = self._k, max(self._k, 1)
        pos = vec(obs.position, (2,), "position").reshape(1, 2)
        rel = np.zeros((1, kp, 2))
        rel[0, :k] = vec(obs.rel, (k, 2), "rel")
        valid = np.zeros((1, kp), dtype=np.bool_)
        if obs.rel_valid is None:
            valid[0, :k] = True
        else:
            rv = np.asarray(obs.rel_valid, dtype=bool)
            if rv.shape != (k,):
                raise ValueError(f"rel_valid must have shape ({k},), got {rv.shape}")
            valid[0, :k] = rv
        away = rows(obs.away, "away")
        robots = rows(obs.robots, "robots")
        v_nbr = np.zeros((kp, 2))
        if obs.v_dwa_nbr is not None:
            v_nbr[:k] = vec(obs.v_dwa_nbr, (k, 2), "v_dwa_nbr")
        cen = S.centroid_estimate(
            0, pos, rel, valid, self._cnt, self._desired_rel, self._offsets, self._dwa[N_ROBOTS]
        )
        self.centroid = np.array(cen)
        if self._refs is None:
            self._start_reference(self.centroid)
        if self._observed_map:
            self._replan(pos[0], away)
        vel = None if obs.velocity is None else vec(obs.velocity, (2,), "velocity")
        mates = mate_velocities(obs.robots_vel, len(robots))
        return self._robot_step(pos, rel, valid, away, robots, v_nbr, dt, vel, mates, obs.away_static)

    def _robot_step(
        self,
        pos: np.ndarray,
        rel: np.ndarray,
        valid: np.ndarray,
        away: np.ndarray,
        robots: np.ndarray,
        v_nbr: np.ndarray,
        dt: float,
        velocity: np.ndarray | None = None,
        mates: np.ndarray | None = None,
        static: np.ndarray | None = None,
    ) -> np.ndarray:
        """The step on the checked observation, as tables of one robot; the state rows swap."""
        mem = self._memory
        mem.fit(len(away))
        refs = self._refs
        assert refs is not None
        t_away, n_away, t_robots, n_robots, safety = self.safety.tables(away, robots, velocity, mates, static)
        if not self.safety.enabled:
            # the law alone, on the rows as given
            one = np.ones(1, dtype=np.int64)
            t_away, n_away = pad(away)[None], one * len(away)
            t_robots, n_robots = pad(robots)[None], one * len(robots)
        ux, uy = S.robot_step(
            0, pos, rel, valid, t_away, n_away, t_robots, n_robots, v_nbr,
            self._w, self._cnt, self._desired_rel, self._offsets, self._c_f,
            (refs.paths[0], refs.cums[0], refs.counts[0], refs.stops[0], refs.n_stops[0]), self._goal_path,
            self._goal_cum, self._state, self._next, (mem.q, mem.normal, mem.shift, mem.count), self._work,
            self._wbuf, np.zeros((max(t_robots.shape[1], 1), 2)), dt, self._prm, self._dwa, safety,
        )
        self._state, self._next = self._next, self._state
        self.safety.swap()
        self._t += dt
        return np.array([ux, uy])

    def _start_reference(self, centroid: np.ndarray) -> None:
        """The first reference, from ``start`` or the first centroid estimate (as the batch part's)."""
        s = self.scenario
        start = centroid.copy() if self._start_arg is None else self._start_arg
        if self.planning:
            starts = np.vstack([np.asarray(s.robots.start, dtype=np.float64), start[None]])
            self._planner = make_planner(s, self._world, starts, self._observed_map)
        points, reachable = initial_reference(s, self._planner, start, None)
        self.unreachable = not reachable
        self.replans = 1 if self.planning else 0
        self._refs = PathTable([points], self._goal_path)

    def _replan(self, pos: np.ndarray, away: np.ndarray) -> None:
        """Planning on the robot's own map: add its points, re-plan every ``replan_period`` if needed."""
        pl = self._planner
        assert pl is not None and self._refs is not None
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
        self._refs.set(0, path.points, goals)
        self._state[0, S.S_PATH] = 0.0
