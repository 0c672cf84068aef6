"""One robot's reactive controller as a small stateful object, for backends that run robot by robot.

The ROS 2 node and the MuJoCo backend call :class:`ReactiveAgent` once per control period with that
robot's observation; it runs the same compiled law as the batch engines
(:func:`omniform.control.reactive.reactive_command` and :func:`~omniform.control.reactive.advance_state`),
so a robot behaves the same on every backend.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.params import (
    CENTROID_SOURCES,
    build_params,
    formation_gain,
    resolve_fixes,
    sensing_period,
)
from omniform.control.reactive import advance_state, centroid_estimate, reactive_command
from omniform.control.reference import advance_reference, cumulative_length, path_point


@dataclass
class AgentObservation:
    """What robot i knows at one control step; vectors in world-aligned axes, robot at the origin.

    Attributes:
        position: (2,) own position from odometry (m).
        rel: (K, 2) p_j − p_i of each graph neighbour, in the order of ``ReactiveAgent.neighbours``.
        rel_valid: (K,) bool, False where the neighbour is not seen (lost); default all True.
        away: (M, 2) p_i − q for the obstacle boundary points q the robot senses.
        robots: (R, 2) p_i − p_j for the other robots it senses (centres), for robot–robot avoidance.
        zeta_nbr: (K, 2) the neighbours' last broadcast ζ_j (zeros if none arrived yet).
        estimate_nbr: (K, 2) the neighbours' broadcast centroid estimates (``consensus`` only).
        centroid: (2,) the central coordinator's centroid (``coordinator`` only, the thesis' master).
        v_dwa_nbr: (K, 2) the neighbours' last broadcast DWA velocities (``DWAAgent`` only, its
            agreement term; zeros if none arrived yet).
    """

    position: np.ndarray
    rel: np.ndarray
    rel_valid: np.ndarray | None = None
    away: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    zeta_nbr: np.ndarray | None = None
    estimate_nbr: np.ndarray | None = None
    centroid: np.ndarray | None = None
    v_dwa_nbr: np.ndarray | None = None


class ReactiveAgent:
    """Robot ``robot`` of ``scenario`` running the reactive law (eq. 3.2–3.11) from local information.

    Args:
        scenario: a validated scenario (gains, fixes, formation, goal, actuator limits).
        robot: the robot's index i.
        period: how often the robot measures its neighbours (s), for the sampled-data bound on its
            formation gain (``params.formation_gain``); default the scenario's sensing period.

    Attributes:
        neighbours: graph neighbours j of i, the row order of every per-neighbour array.
        zeta: (2,) ζ_i, to broadcast to the neighbours after each :meth:`step`.
        estimate: (2,) the robot's centroid estimate, to broadcast in ``consensus`` mode.
        reference: (2,) the point of the centroid reference the robot currently steers to.
    """

    def __init__(self, scenario: Scenario, robot: int, period: float | None = None):
        n = len(scenario.formation.positions)
        if not 0 <= robot < n:
            raise ValueError(f"robot index {robot} is out of range for {n} robots (0..{n - 1})")
        desired = np.asarray(scenario.formation.positions, dtype=np.float64)
        edges = scenario.formation.edge_array()
        weights = scenario.formation.weight_array()
        nb: list[tuple[int, float]] = []
        for (a, b), w in zip(edges, weights, strict=True):
            if a == robot:
                nb.append((int(b), float(w)))
            elif b == robot:
                nb.append((int(a), float(w)))
        nb.sort()
        self.robot = robot
        self.neighbours: tuple[int, ...] = tuple(j for j, _ in nb)
        k = len(nb)
        self._w = np.array([w for _, w in nb], dtype=np.float64).reshape(k)
        self._desired_rel = (desired[list(self.neighbours)] - desired[robot]).reshape(k, 2)
        self._dofs = desired.mean(axis=0) - desired[robot]
        self._prm = build_params(scenario)
        kappa = resolve_fixes(scenario.controller).sampled_gain
        p_s = sensing_period(scenario) if period is None else float(period)
        self.c_f = formation_gain(float(scenario.controller.gains.c_f), p_s, float(self._w.sum()), kappa)
        self._mode = CENTROID_SOURCES[scenario.controller.centroid]
        g = scenario.goal
        path = g.waypoints if g.waypoints is not None else [g.position]
        self._path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        self._cum = cumulative_length(self._path)
        self.reset()

    def reset(self) -> None:
        """Forget all controller state (ζ, γ, ρ, reference progress, consensus correction)."""
        self.zeta = np.zeros(2)
        self.gamma = np.zeros(2)
        self.rho = np.zeros(2)
        self._e_prev = np.zeros(2)
        self._q = np.zeros(2)
        self.estimate = np.zeros(2)
        self.ref_s = 0.0
        self._first = True

    @property
    def reference(self) -> np.ndarray:
        return np.asarray(path_point(self._path, self._cum, self.ref_s))

    @property
    def goal_reached_reference(self) -> bool:
        """True once the robot's reference has reached the end of the path."""
        return bool(self.ref_s >= self._cum[-1] - 1e-9)

    def step(self, obs: AgentObservation, dt: float | None = None) -> np.ndarray:
        """The command u_i (2,) in m/s for this observation, then the state advanced by ``dt``.

        Args:
            obs: the robot's observation.
            dt: time since the previous step (s); default the scenario's ``sim.dt``.

        Raises:
            ValueError: arrays of the wrong shape or non-finite values.
        """
        k = len(self.neighbours)
        prm = self._prm
        if dt is not None:
            if not np.isfinite(dt) or dt <= 0:
                raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
            prm = prm.copy()
            prm[P.DT] = dt
        pos = _vec(obs.position, (2,), "position")
        rel = _vec(obs.rel, (k, 2), "rel")
        valid = np.ones(k, dtype=bool) if obs.rel_valid is None else np.asarray(obs.rel_valid, dtype=bool)
        if valid.shape != (k,):
            raise ValueError(f"rel_valid must have shape ({k},), got {valid.shape}")
        away = _rows(obs.away, "away")
        robots = _rows(obs.robots, "robots")
        znb = np.zeros((k, 2)) if obs.zeta_nbr is None else _vec(obs.zeta_nbr, (k, 2), "zeta_nbr")
        cen = np.zeros(2)
        if self._mode == CENTROID_SOURCES["coordinator"]:
            if obs.centroid is None:
                raise ValueError("centroid source 'coordinator' needs obs.centroid (the coordinator's value)")
            cen = _vec(obs.centroid, (2,), "centroid")
        ex_, ey_ = centroid_estimate(
            self._mode, pos[0], pos[1], self._dofs[0], self._dofs[1], self._q[0], self._q[1], cen[0], cen[1]
        )
        self.estimate = np.array([ex_, ey_])
        rx, ry = path_point(self._path, self._cum, self.ref_s)
        ex, ey = ex_ - rx, ey_ - ry
        w = np.where(valid, self._w, 0.0)
        scratch = np.zeros((max(len(away), len(robots), 1), 2))
        ux, uy, dzx, dzy = reactive_command(
            _pad(rel),
            _pad(self._desired_rel),
            _pad1(w),
            k,
            self.c_f,
            _pad(away),
            len(away),
            _pad(robots),
            len(robots),
            self.zeta,
            _pad(znb),
            self.gamma,
            self.rho,
            ex,
            ey,
            scratch,
            prm,
        )
        z, g, r = self.zeta, self.gamma, self.rho
        zx, zy, gx, gy, rx_, ry_ = advance_state(
            z[0],
            z[1],
            dzx,
            dzy,
            g[0],
            g[1],
            r[0],
            r[1],
            self._e_prev[0],
            self._e_prev[1],
            ex,
            ey,
            self._first,
            prm,
        )
        self.zeta, self.gamma, self.rho = np.array([zx, zy]), np.array([gx, gy]), np.array([rx_, ry_])
        self._e_prev = np.array([ex, ey])
        self.ref_s = float(advance_reference(self.ref_s, ex, ey, float(self._cum[-1]), prm))
        if self._mode == CENTROID_SOURCES["consensus"] and k:
            est_nbr = (
                np.tile(self.estimate, (k, 1))
                if obs.estimate_nbr is None
                else _vec(obs.estimate_nbr, (k, 2), "estimate_nbr")
            )
            grad = np.sum(self._w[:, None] * (self.estimate - est_nbr), axis=0)
            self._q = self._q - prm[P.K_CONSENSUS] * grad * prm[P.DT]
        self._first = False
        return np.array([ux, uy])


def _vec(x: object, shape: Sequence[int], name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _rows(x: object, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).reshape(-1, 2) if np.size(np.asarray(x)) else np.zeros((0, 2))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _pad(a: np.ndarray) -> np.ndarray:
    """At least one row, so the compiled law never sees an empty array (rows beyond counts unused)."""
    return np.ascontiguousarray(a if len(a) else np.zeros((1, 2)))


def _pad1(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a if len(a) else np.zeros(1))
