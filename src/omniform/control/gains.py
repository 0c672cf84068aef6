"""The one place that decides the gains a robot actually uses, for every backend.

The scenario's ``controller.gains`` are what the user asked for; the formation gain a robot can use
depends on how often its neighbours' positions reach its formation term and how late:

* the simulators (fused kernel, stepped engine, MuJoCo): every ``sim.dt`` (ideal sensing, and lidar
  sensing with the teammates' broadcast odometry between scans), or every scan period (lidar without
  ``sensing.perception.broadcast_motion``), with no delay — but for the broadcast odometry under a
  ``comms`` section, which arrives ``delay`` + ``jitter`` late at the most;
* the ROS 2 agent: every control period (``control_rate``) with ``link_latency`` of delay on top,
  or every scan period without the motion broadcast.

Every backend describes that with a :class:`LoopTiming` and asks :func:`formation_gains`, which
applies one rule (:func:`formation_gain`), and, where the plant follows the command with a lag
(MuJoCo's velocity servo, :func:`plant_lag`), a second (:func:`lag_gain`); :func:`gains_used` is
what the run summary reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from omniform.config import Scenario
from omniform.control.params import resolve_fixes, robot_safe_distance


@dataclass(frozen=True)
class LoopTiming:
    """How a backend closes the formation loop.

    Attributes:
        period: s between updates of the neighbour positions the formation term uses (0: continuous).
        latency: s of delay on top of the period (network, scheduling); 0 in the simulators.
    """

    period: float
    latency: float = 0.0

    @property
    def delay(self) -> float:
        """period + latency (s): what the bound is computed for."""
        return float(self.period) + float(self.latency)


def formation_gain(c_f: float, period: float, degree: float, kappa: float) -> float:
    """The formation gain a robot may use when its neighbours' positions reach it every ``period``
    s: min(c_f, κ / (2 T d_i)).

    Held for T seconds, the formation term is the sampled consensus x_{k+1} = (I − T C L) x_k with
    C = diag(c_i) (eq. 3.4 with per-robot gains). By Gershgorin every eigenvalue of C L lies in
    [0, max_i 2 c_i d_i], so c_i ≤ κ / (2 T d_i) bounds T λ ≤ κ: κ < 2 is stable, κ ≤ 1 does not
    overshoot. A delay τ, ẋ = −c L x(t − τ), is stable while c λ_max τ < π/2, so the same bound with
    T = period + latency also covers delays up to about (π/2)·T/κ. Each robot computes its bound from
    its own weighted degree d_i = Σ_j w_ij (local information). With c_f = 10, T = 1/5.5 s and d_i = 2
    the thesis gain gives T λ up to 7.3 (divergent); the bound is 1.375 /s. ``kappa`` 0, or no
    sampling (T = 0), keeps c_f.
    """
    if kappa <= 0 or degree <= 0 or period <= 0:
        return c_f
    return min(c_f, kappa / (2.0 * period * degree))


def simulator_timing(scenario: Scenario) -> LoopTiming:
    """The simulators' loop: the scan period in lidar mode without the motion broadcast, else sim.dt;
    in lidar mode with the broadcast under ``comms``, its ``delay`` + ``jitter`` as latency (the
    teammates' motion between scans reaches the formation term through those messages)."""
    s = scenario
    if s.sensing.mode == "lidar" and not s.sensing.perception.broadcast_motion:
        return LoopTiming(1.0 / float(s.sensing.lidar.rate_hz))
    if s.sensing.mode == "lidar" and s.comms.enabled:
        return LoopTiming(float(s.sim.dt), float(s.comms.delay) + float(s.comms.jitter))
    return LoopTiming(float(s.sim.dt))


def plant_lag(scenario: Scenario) -> float:
    """The plant's velocity response time τ (s): how long the body takes to follow a commanded
    velocity. MuJoCo's chassis follows it through a velocity servo, m v̇ = k (u − v), so
    τ = ``mujoco.body_mass`` / ``mujoco.servo_gain`` (0.02 s for the Nexus); the 2D engines apply the
    command within the step (τ = 0)."""
    if str(scenario.backend) != "mujoco":
        return 0.0
    m = scenario.mujoco
    return float(m.body_mass) / float(m.servo_gain)


def lag_gain(c_f: float, lag: float, degree: float, kappa: float) -> float:
    """The formation gain a robot may use through a plant that follows the command with a first-order
    lag τ: min(c_f, κ / (8 τ d_i)).

    Each mode λ of c L through the lag, τ s² + s + c λ = 0, is critically damped at c λ = 1/(4 τ);
    by Gershgorin λ ≤ 2 d_i, so c_i ≤ κ / (8 τ d_i) keeps every mode's damping ratio at or above
    1/√κ (κ 1: no mode rings). The thesis square in MuJoCo (d_i = 2, τ = 0.02 s): 3.125 /s instead
    of 15, where the formation rang (docs/mujoco.md). ``kappa`` 0 or no lag keeps c_f.
    """
    if kappa <= 0 or degree <= 0 or lag <= 0:
        return c_f
    return min(c_f, kappa / (8.0 * lag * degree))


def robot_degrees(scenario: Scenario) -> np.ndarray:
    """(N,) each robot's weighted degree d_i = Σ_j w_ij (the diagonal of the Laplacian)."""
    return np.diag(scenario.formation.laplacian()).astype(np.float64)


def formation_gains(scenario: Scenario, timing: LoopTiming | None = None) -> np.ndarray:
    """(N,) the formation gain each robot uses: ``controller.gains.c_f`` bounded by
    :func:`formation_gain` with κ = ``controller.fixes.sampled_gain`` for ``timing`` (default
    :func:`simulator_timing`) and by :func:`lag_gain` with κ = ``controller.fixes.lag_gain`` for
    the plant's lag (:func:`plant_lag`); the fixes as ``params.resolve_fixes`` resolves them."""
    t = simulator_timing(scenario) if timing is None else timing
    fixes = resolve_fixes(scenario.controller)
    lag = plant_lag(scenario)
    c_f = float(scenario.controller.gains.c_f)
    return np.array([
        lag_gain(formation_gain(c_f, t.delay, float(d), fixes.sampled_gain), lag, float(d), fixes.lag_gain)
        for d in robot_degrees(scenario)
    ])


def diffusion_gain(scenario: Scenario) -> float:
    """The diffusion gain c_ζ (1/s) the robots use: ``controller.gains.c_zeta``, bounded for the
    delay of the messages that carry ζ (``comms.delay`` + ``comms.jitter``).

    Eq. 3.9 diffuses ζ over the graph, ζ̇ = −c_ζ L ζ + ..., with the neighbours' ζ_j a delay τ old:
    ζ̇_i = −c_ζ Σ_j w_ij (ζ_i − ζ_j(t − τ)). Like the formation term's bound
    (:func:`formation_gain`), that consensus is stable while c_ζ λ_max τ < π/2, λ_max the largest
    eigenvalue of the weighted Laplacian; the gain is capped at half of that,
    c_ζ ≤ π / (4 λ_max τ), so it does not ring. The hexagon of hexagon-field (λ_max 6) at
    τ = 0.1 s: 1.31 /s instead of 10 (which stalls a sixth of the episodes at 20 % loss). The
    formation graph is part of every robot's configuration, so λ_max is known to each. No delay:
    the gain as given.
    """
    c = float(scenario.controller.gains.c_zeta)
    comms = scenario.comms
    tau = float(comms.delay) + float(comms.jitter)
    if tau <= 0.0 or c <= 0.0:
        return c
    lam = float(np.linalg.eigvalsh(np.asarray(scenario.formation.laplacian(), dtype=np.float64)).max())
    if lam <= 0.0:
        return c
    return min(c, math.pi / (4.0 * lam * tau))


def gains_used(scenario: Scenario, timing: LoopTiming | None = None) -> dict[str, Any]:
    """The gains the robots use, for the run summary: every ``controller.gains`` value as given,
    ``c_f`` as the list of the robots' effective formation gains, and the loop it was bounded for."""
    t = simulator_timing(scenario) if timing is None else timing
    g = scenario.controller.gains.model_dump()
    g["c_f"] = [round(float(x), 6) for x in formation_gains(scenario, t)]
    g["c_zeta"] = round(diffusion_gain(scenario), 6)
    g["loop_period_s"] = round(t.delay, 6)
    g["plant_lag_s"] = round(plant_lag(scenario), 6)
    g["robot_safe_distance"] = round(robot_safe_distance(scenario), 6)
    return g
