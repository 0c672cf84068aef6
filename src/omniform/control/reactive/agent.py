"""One robot's reactive law as a small stateful object (``core.parts.RobotLaw``), for backends that
run robot by robot (the ROS 2 agent): a thin adapter over the law's one per-robot step,
:func:`omniform.control.reactive.step.robot_step`, with the robot's state row held here."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.gains import LoopTiming, formation_gains
from omniform.control.params import CENTROID_SOURCES, build_params
from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.reactive.batch import desired_offsets
from omniform.control.reference import cumulative_length, path_point
from omniform.control.safety.guard import RobotTables
from omniform.control.safety.params import build_safety_params
from omniform.core.types import RobotObservation
from omniform.formation.graph import neighbour_table


class ReactiveAgent:
    """Robot ``robot`` of ``scenario`` running the reactive law (eq. 3.2–3.11) from local information.

    Args:
        scenario: a validated scenario (gains, fixes, formation, goal, actuator limits).
        robot: the robot's index i.
        timing: the loop the robot closes (``control.gains.LoopTiming``), for its effective
            formation gain; default the simulators' (``gains.simulator_timing``).

    Attributes:
        neighbours: graph neighbours j of i in the order of ``formation.graph.neighbour_table`` (the
            batch engines' slot order), the row order of every per-neighbour array.
        c_f: the robot's effective formation gain (1/s).
        zeta: (2,) ζ_i, to broadcast to the neighbours after each :meth:`step`.
        estimate: (2,) the robot's centroid estimate, to broadcast in ``consensus`` mode.
        v_dwa: None (the reactive law has no DWA velocity); unreachable: always False.
    """

    v_dwa: np.ndarray | None = None
    unreachable = False

    def __init__(self, scenario: Scenario, robot: int, timing: LoopTiming | None = None):
        n = scenario.n_robots
        if not 0 <= robot < n:
            raise ValueError(f"robot index {robot} is out of range for {n} robots (0..{n - 1})")
        desired = scenario.formation.position_array()
        f = scenario.formation
        nbr, nbr_w, nbr_cnt = neighbour_table(n, f.edge_array(), f.weight_array())
        k = int(nbr_cnt[robot])
        self.robot = robot
        self.neighbours: tuple[int, ...] = tuple(int(j) for j in nbr[robot, :k])
        kp = max(k, 1)
        self._k = k
        # robot i's rows of the law's tables, as tables of one robot
        self._w = np.ascontiguousarray(nbr_w[robot : robot + 1, :kp], dtype=np.float64)
        self._cnt = np.array([k], dtype=np.int64)
        self._desired_rel = np.zeros((1, kp, 2))
        for a in range(k):
            self._desired_rel[0, a] = desired[nbr[robot, a]] - desired[robot]
        self._dofs = np.ascontiguousarray(desired_offsets(desired)[robot : robot + 1])
        self._prm = build_params(scenario)
        self.c_f = float(formation_gains(scenario, timing)[robot])
        self._c_f = np.array([self.c_f])
        self.safety = RobotTables(build_safety_params(scenario, timing), n - 1)
        self._mode = CENTROID_SOURCES[scenario.controller.centroid]
        g = scenario.goal
        path = g.waypoints if g.waypoints is not None else [g.position]
        self.follow(np.asarray(path, dtype=np.float64).reshape(-1, 2))
        self.reset()

    def follow(self, path: np.ndarray) -> None:
        """Steer along ``path``: (W, 2) centroid reference points, or (W, 4) with the formation's
        scale and rotation at each (``planning.squeeze``, the simulators' planned reference)."""
        a = np.asarray(path, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] not in (2, 4) or len(a) == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"a reference path must be a finite (W, 2) or (W, 4) array, got shape {a.shape}")
        self._path = np.ascontiguousarray(a)
        self._cum = cumulative_length(self._path)

    def reset(self) -> None:
        """Forget all controller state (ζ, γ, ρ, reference progress, consensus correction)."""
        self._state = R.initial_state(1)
        self._next = R.initial_state(1)
        self.safety.reset()
        self.estimate = np.zeros(2)

    @property
    def zeta(self) -> np.ndarray:
        return self._state[0, R.ZETA_X : R.ZETA_Y + 1].copy()

    @property
    def ref_s(self) -> float:
        return float(self._state[0, R.REF_S])

    @property
    def reference(self) -> np.ndarray:
        return np.asarray(path_point(self._path, self._cum, self.ref_s))

    @property
    def goal_reached_reference(self) -> bool:
        """True once the robot's reference has reached the end of the path."""
        return bool(self.ref_s >= self._cum[-1] - 1e-9)

    def step(self, obs: RobotObservation, dt: float | None = None) -> np.ndarray:
        """The command u_i (2,) in m/s for this observation, then the state advanced by ``dt``.

        Args:
            obs: the robot's observation.
            dt: time since the previous step (s); default the scenario's ``sim.dt``.

        Raises:
            ValueError: arrays of the wrong shape or non-finite values.
        """
        k = self._k
        prm = self._prm
        if dt is not None:
            if not np.isfinite(dt) or dt <= 0:
                raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
            prm = prm.copy()
            prm[P.DT] = dt
        pos = vec(obs.position, (2,), "position")
        rel = vec(obs.rel, (k, 2), "rel")
        valid = np.ones(k, dtype=bool) if obs.rel_valid is None else np.asarray(obs.rel_valid, dtype=bool)
        if valid.shape != (k,):
            raise ValueError(f"rel_valid must have shape ({k},), got {valid.shape}")
        away = rows(obs.away, "away")
        robots = rows(obs.robots, "robots")
        znb = np.zeros((k, 2)) if obs.zeta_nbr is None else vec(obs.zeta_nbr, (k, 2), "zeta_nbr")
        cen = np.zeros(2)
        if self._mode == CENTROID_SOURCES["coordinator"]:
            if obs.centroid is None:
                raise ValueError("centroid source 'coordinator' needs obs.centroid (the coordinator's value)")
            cen = vec(obs.centroid, (2,), "centroid")
        est = R.estimate(
            0, self._state, pos[0], pos[1], self._dofs[0], cen[0], cen[1], self._mode, self._path, self._cum
        )
        self.estimate = np.array(est)
        est_nbr = (
            np.tile(self.estimate, (k, 1))
            if obs.estimate_nbr is None
            else vec(obs.estimate_nbr, (k, 2), "estimate_nbr")
        )
        vel = None if obs.velocity is None else vec(obs.velocity, (2,), "velocity")
        mates = mate_velocities(obs.robots_vel, len(robots))
        static = obs.away_static
        t_away, n_away, t_robots, n_robots, safety = self.safety.tables(away, robots, vel, mates, static)
        if not self.safety.enabled:
            # the law alone, on the rows as given
            one = np.ones(1, dtype=np.int64)
            t_away, n_away = pad(away)[None], one * len(away)
            t_robots, n_robots = pad(robots)[None], one * len(robots)
        ux, uy = R.robot_step(
            0, pos.reshape(1, 2), pad(rel)[None], pad1(valid, np.bool_)[None], t_away, n_away, t_robots,
            n_robots, pad(znb), pad(est_nbr), cen[0], cen[1], self._w, self._cnt, self._desired_rel,
            self._dofs, self._path, self._cum, self._c_f, self._state, self._next, np.zeros(max(k, 1)),
            np.zeros((max(t_away.shape[1], t_robots.shape[1], 1), 2)), prm, safety,
        )
        self._state, self._next = self._next, self._state
        self.safety.swap()
        return np.array([ux, uy])


def vec(x: object, shape: Sequence[int], name: str) -> np.ndarray:
    """``x`` as a float array of ``shape``; ValueError naming ``name`` for another shape or NaN/inf."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def rows(x: object, name: str) -> np.ndarray:
    """``x`` as (M, 2) float rows (M may be 0); ValueError naming ``name`` for NaN/inf."""
    a = np.asarray(x, dtype=np.float64).reshape(-1, 2) if np.size(np.asarray(x)) else np.zeros((0, 2))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def mate_velocities(x: object | None, n: int) -> np.ndarray | None:
    """The teammates' broadcast velocities (``RobotObservation.robots_vel``) as (n, 2) rows for
    the n rows of ``robots``, NaN rows (none arrived) kept; None stays None. ValueError for
    another shape or an infinite value."""
    if x is None:
        return None
    a = np.asarray(x, dtype=np.float64).reshape(-1, 2) if np.size(np.asarray(x)) else np.zeros((0, 2))
    if a.shape != (n, 2):
        raise ValueError(f"robots_vel must have one row per row of robots, shape ({n}, 2), got {a.shape}")
    if np.isinf(a).any():
        raise ValueError("robots_vel contains inf")
    return a


def pad(a: np.ndarray) -> np.ndarray:
    """At least one row, so the compiled law never sees an empty array (rows beyond counts unused)."""
    return np.ascontiguousarray(a if len(a) else np.zeros((1, 2)))


def pad1(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """At least one entry (see :func:`pad`)."""
    return np.ascontiguousarray(a if len(a) else np.zeros(1, dtype=dtype), dtype=dtype)
