"""The safety filter's problem written out independently in numpy, solved by a QP library.

The reference the compiled filter is checked against (tests and ``benchmarks/bench_safety.py``):
the speed and acceleration K-gons and the barrier half-planes (B2)–(B4) of docs/safety.md built
from their formulas, solved by quadprog (Goldfarb–Idnani dual active set, through qpsolvers), and
its verdict on slightly shrunk and grown problems to tell a robust verdict from a degenerate one.
"""

from __future__ import annotations

import math

import numpy as np
import qpsolvers

from omniform.config import load_scenario
from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.filter import safe_command, work_arrays
from omniform.control.safety.guard import NO_INDEX, no_edges
from omniform.control.safety.params import build_safety_params
from omniform.control.safety.tracking import initial_state


def safety_params(**keys: float | int | bool) -> np.ndarray:
    """The parameter vector of thesis-numerical (default variant, Nexus actuator at 10 ms) with
    ``controller.safety`` keys overridden; ``profile=False`` switches the actuator profile off,
    ``period`` sets ``sim.dt``, ``radius`` sets ``robots.radius``."""
    profile = bool(keys.pop("profile", True))
    period = keys.pop("period", None)
    radius = keys.pop("radius", None)
    # the Nexus actuator at 10 ms, as thesis-numerical was before issue 18 made it the thesis' own
    # numerical example (no acceleration limit, 1 ms steps)
    s = load_scenario("thesis-numerical", ["actuator.max_accel=1.0", "actuator.deadzone=0.03",
                                           "actuator.min_speed=0.1", "sim.dt=0.01"])
    data = s.model_dump()
    data["controller"]["safety"].update(keys)
    data["actuator"]["enabled"] = profile
    if period is not None:
        data["sim"]["dt"] = float(period)
    if radius is not None:
        data["robots"]["radius"] = float(radius)
    return build_safety_params(type(s).model_validate(data))


def limit_halfplanes(prm: np.ndarray, vx: float, vy: float) -> tuple[np.ndarray, np.ndarray]:
    """G u ≤ h of the speed K-gon inscribed in ‖u‖ ≤ V and the acceleration K-gon inscribed in
    ‖u − v‖ ≤ a·T, edge normals at angles 2πk/K: (2K, 2), (2K,)."""
    k = int(prm[S.SIDES])
    phi = 2 * np.pi * np.arange(k) / k
    normals = np.column_stack([np.cos(phi), np.sin(phi)])
    inner = math.cos(math.pi / k)
    h_speed = np.full(k, prm[S.V_MAX] * inner)
    h_acc = prm[S.A_MAX] * prm[S.PERIOD] * inner + normals @ np.array([vx, vy])
    return np.vstack([normals, normals]), np.concatenate([h_speed, h_acc])


def allowed_speed(d: float, prm: np.ndarray) -> float:
    """s(d) from its definition: the root s ≥ 0 of s·T + s²/(2a) = d (a = β·a_max·cos(π/K)); for
    d < 0 max(d/T, −a·T/2)."""
    a = prm[S.BRAKING] * prm[S.A_MAX] * math.cos(math.pi / prm[S.SIDES])
    t = prm[S.DELAY]
    if d < 0:
        return max(d / t, -0.5 * a * t)
    return a * (-t + math.sqrt(t * t + 2 * d / a))


def allowance(prm: np.ndarray) -> float:
    """The profile allowance: the path to a stop from deadzone + a·T at a, commands held T + τ."""
    if prm[S.PROFILE] < 0.5:
        return 0.0
    v_b = prm[S.DEADZONE] + prm[S.A_MAX] * prm[S.PERIOD]
    return v_b * prm[S.DELAY] + v_b * v_b / (2 * prm[S.A_MAX])


def barrier_halfplanes(
    prm: np.ndarray, away: np.ndarray, robots: np.ndarray, w_obs: np.ndarray, w_rob: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """G u ≤ h of (B3) for the rows p_i − q of ``away`` (M, 2) and (B4) for p_i − p_j of ``robots``
    (R', 2), with the points' velocities w_obs (M, 2) and w_rob (R', 2)."""
    r, margin, share = prm[S.RADIUS], prm[S.MARGIN] + allowance(prm), prm[S.SHARE]
    g, h = [], []
    for row, w in zip(away, w_obs, strict=True):
        n = row / np.linalg.norm(row)
        chat = max(float(n @ w), 0.0)
        d = np.linalg.norm(row) - r - margin - prm[S.ESCAPE] * chat
        g.append(-n)
        h.append(allowed_speed(d, prm) - chat)
    for row, w in zip(robots, w_rob, strict=True):
        n = row / np.linalg.norm(row)
        d = np.linalg.norm(row) - 2 * r - margin
        s = allowed_speed(d, prm)
        g.append(-n)
        h.append(min(share * s + max(-float(n @ w), 0.0), s - float(n @ w)))
    return np.array(g).reshape(-1, 2), np.array(h)


def reference_qp(unom: np.ndarray, g: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """argmin ‖u − u_nom‖² s.t. G u ≤ h by quadprog; None when it finds the constraints inconsistent."""
    return qpsolvers.solve_qp(np.eye(2), -np.asarray(unom, dtype=float), g, h, solver="quadprog")


def verdict(g: np.ndarray, h: np.ndarray, tol: float = 1e-7) -> bool | None:
    """quadprog's feasibility verdict on {G u ≤ h} where it is robust: True if the set shrunk by
    ``tol`` (every row moved inward by tol) is still feasible, False if the set grown by tol is
    empty, None in between (within tol of changing its verdict: no solver's answer is defined)."""
    zero = np.zeros(2)
    norms = np.linalg.norm(g, axis=1)
    if reference_qp(zero, g, h - tol * norms) is not None:
        return True
    if reference_qp(zero, g, h + tol * norms) is None:
        return False
    return None


class Tables:
    """The tables of one episode with R robots that ``safe_command`` reads and writes.

    Fill ``odom``, ``vel``, ``away``/``n_away``, ``robots``/``n_robots`` (and the broadcast
    velocities) per step, call :meth:`command` for each robot, then :meth:`swap` the state tables.
    """

    def __init__(self, prm: np.ndarray, robots: int, m: int, r: int):
        m, r = max(m, 1), max(r, 1)
        self.prm = prm
        self.odom = np.zeros((robots, 2))
        self.vel = np.zeros((robots, 2))
        self.away = np.zeros((robots, m, 2))
        self.n_away = np.zeros(robots, dtype=np.int64)
        self.robots = np.zeros((robots, r, 2))
        self.n_robots = np.zeros(robots, dtype=np.int64)
        self.robots_vel = np.zeros((robots, r, 2))
        self.robots_vel_known = np.zeros((robots, r), dtype=np.bool_)
        self.away_static = np.zeros((robots, m), dtype=np.bool_)
        self.state = initial_state(robots, m, r)
        self.new_state = self.state.copy()
        self.rows, self.poly = work_arrays(m, r, prm)
        # the graph neighbours a payload's edge rows bound (none unless a test sets them)
        self.form = (*no_edges(robots), NO_INDEX)

    def command(self, i: int, ux: float, uy: float) -> tuple[float, float, int, float]:
        """Robot i's safe command (u_x, u_y, status, h_min); its new state row goes to new_state."""
        return safe_command(
            i, ux, uy, self.odom, self.vel, self.away, self.n_away, self.robots, self.n_robots,
            self.robots_vel, self.robots_vel_known, self.away_static, self.state, self.new_state, self.rows,
            self.poly, self.prm, self.form,
        )

    def swap(self) -> None:
        """The new state rows become the current ones (after every robot of the step)."""
        self.state, self.new_state = self.new_state, self.state
