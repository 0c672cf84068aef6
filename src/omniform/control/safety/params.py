"""The safety filter's parameters resolved from a scenario into one float vector (like
:mod:`omniform.control.params` for the laws).

The compiled filter reads the scalars by the index constants below; after them the vector holds
the unit vectors of the regular K-gon both limit polygons are made of (K = ``polygon_sides``):
the outward edge normals (cos φ_k, sin φ_k), φ_k = 2πk/K, from ``NORMALS``, and the vertex
directions (cos(φ_k + π/K), sin(φ_k + π/K)) from ``NORMALS + 2K``. Precomputing them keeps
trigonometry out of the per-robot step.
"""

from __future__ import annotations

import math

import numpy as np

from omniform.config import ControllerConfig, Scenario
from omniform.config.payload import edge_error_bound
from omniform.control.gains import LoopTiming

(
    ENABLED,
    MARGIN,
    SHARE,
    BRAKING,
    SIDES,
    VEL_GAIN,
    MATCH_DIST,
    V_MAX,
    A_MAX,
    PERIOD,
    DELAY,
    RADIUS,
    PROFILE,
    DEADZONE,
    MIN_SPEED,
    S_WIDTH,
    ALLOWANCE,
    RANGE,
    ESCAPE,
    EDGE_BOUND,
    INNER,
    NORMALS,
) = range(22)


def safety_enabled(controller: ControllerConfig) -> bool:
    """``controller.safety.enabled``, null resolved by the variant: on in ``default``, off in
    ``thesis`` (the equations as written)."""
    flag = controller.safety.enabled
    return controller.variant != "thesis" if flag is None else bool(flag)


def build_safety_params(scenario: Scenario, timing: LoopTiming | None = None) -> np.ndarray:
    """(NORMALS + 4K,) float64 parameter vector of the safety filter for a validated scenario.

    Args:
        scenario: the scenario (``controller.safety``, ``actuator``, ``robots.radius``, ``sim.dt``).
        timing: the loop the filter runs in: ``period`` = s between two calls for one robot (the
            command is held that long; ``sim.dt`` in the simulators, the control period in the
            ROS agent), ``latency`` = s before a command takes effect. Default: ``sim.dt``, no
            latency.

    Raises:
        ValueError: a period that is not a finite number > 0, or a latency < 0.
    """
    period = float(scenario.sim.dt) if timing is None else float(timing.period)
    latency = 0.0 if timing is None else float(timing.latency)
    if not (math.isfinite(period) and period > 0.0):
        raise ValueError(f"safety filter: the control period must be a finite number > 0 s, got {period}")
    if not (math.isfinite(latency) and latency >= 0.0):
        raise ValueError(f"safety filter: the latency must be a finite number >= 0 s, got {latency}")
    cfg = scenario.controller.safety
    act = scenario.actuator
    k = int(cfg.polygon_sides)
    p = np.zeros(NORMALS + 4 * k)
    p[ENABLED] = float(safety_enabled(scenario.controller))
    p[MARGIN] = cfg.margin
    p[SHARE] = cfg.share
    p[BRAKING] = cfg.braking_share
    p[SIDES] = k
    p[INNER] = math.cos(math.pi / k)  # the K-gons' inradius / circumradius (as the kernels computed it)
    p[VEL_GAIN] = cfg.velocity_gain
    p[MATCH_DIST] = cfg.match_distance
    p[V_MAX] = act.max_speed
    p[A_MAX] = accel_bound(scenario, period)
    p[PERIOD] = period
    p[DELAY] = period + latency
    p[RADIUS] = scenario.robots.radius
    p[PROFILE] = float(act.enabled)
    p[DEADZONE] = act.deadzone
    p[MIN_SPEED] = act.min_speed
    p[S_WIDTH] = act.s_curve_width
    p[ALLOWANCE] = profile_allowance(scenario, period, latency)
    p[RANGE] = cfg.range
    p[ESCAPE] = cfg.escape_time
    # a payload's bound on every graph edge's error (barrier (B5)); 0: none
    pl = scenario.payload
    p[EDGE_BOUND] = edge_error_bound(scenario) if pl is not None and pl.hold_formation else 0.0
    phi = 2.0 * np.pi * np.arange(k) / k
    p[NORMALS : NORMALS + 2 * k] = np.column_stack([np.cos(phi), np.sin(phi)]).ravel()
    p[NORMALS + 2 * k :] = np.column_stack([np.cos(phi + np.pi / k), np.sin(phi + np.pi / k)]).ravel()
    return p


def profile_allowance(scenario: Scenario, period: float, latency: float = 0.0) -> float:
    """The clearance (m) the filter keeps beyond ``margin`` for the actuator profile's low speeds.

    The Nexus profile (thesis §4.2.2) drives no command between 0 and its deadzone as given (it
    brakes toward 0), so a velocity in that band is only passed through; there the filter picks
    among a full acceleration step toward the velocity it wants and braking (``profile.realise``)
    and may overrun that velocity. It happens only below v_b = deadzone + a·T, from where the
    robot travels at most v_b·(T + τ) + v_b²/(2a) before it stops, which is this allowance (0 with
    the profile off): 1.2 mm for the Nexus at T = 0.01 s.
    """
    act = scenario.actuator
    if not act.enabled:
        return 0.0
    a = accel_bound(scenario, period)
    v_b = float(act.deadzone) + a * period
    return v_b * (period + latency) + v_b * v_b / (2.0 * a)


def accel_bound(scenario: Scenario, period: float) -> float:
    """The acceleration (m/s²) the filter works with: ``actuator.max_accel``, or with no limit
    (null) 2·max_speed/period, the least from which every velocity of the speed disc reaches every
    other within one period (so the limit polygon never cuts, and every figure stays finite)."""
    return min(scenario.actuator.accel_limit, 2.0 * float(scenario.actuator.max_speed) / period)


def polygon_sides(prm: np.ndarray) -> int:
    """K, the sides of the limit polygons, of a parameter vector."""
    return int(prm[SIDES])
