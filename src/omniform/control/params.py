"""Controller, actuator and success parameters resolved from a scenario into one float array.

The numba kernels read parameters by the index constants below; :func:`resolve_fixes` is the one
place that says what the ``thesis`` and ``default`` variants differ in (docs/controller.md gives
the measured effect of each fix). The gains a robot actually uses are decided in
:mod:`omniform.control.gains`; ``C_F`` here is the formation gain as the scenario gives it.

A limit the scenario switches off (``actuator.max_accel: null``, ``success.stall_time: null``) is
``inf`` here: the kernels' comparisons against it (``dv > max_accel·dt``, ``t − t_best > stall``)
are then never true, so "off" needs no branch of its own in any engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omniform.config import ControllerConfig, Scenario

#: ``controller.robot_safe_distance`` by default: at most this (m) ...
ROBOT_SAFE_MAX = 0.3
#: ... and at most this share of the least gap between two robot bodies in the desired formation
ROBOT_SAFE_SHARE = 0.9


def formation_body_gap(s: Scenario) -> float:
    """The least distance (m) between two robot bodies in the desired formation: min over pairs
    of ‖p*_i − p*_j‖ − 2 r (inf for one robot)."""
    p = s.formation.position_array()
    if len(p) < 2:
        return float("inf")
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    return float(d[np.triu_indices(len(p), 1)].min()) - 2.0 * float(s.robots.radius)


def robot_safe_distance(s: Scenario) -> float:
    """The body distance (m) below which robots push each other off (eq. 3.7 on teammates): the
    scenario's ``controller.robot_safe_distance``, or by default min(:data:`ROBOT_SAFE_MAX`,
    :data:`ROBOT_SAFE_SHARE` × :func:`formation_body_gap`).

    A push that acts in the desired formation itself fights the formation term for ever: the
    thesis' 0.8 m Nexus square (bodies 0.22 m apart) with the former fixed default 0.3 m limit-cycled
    and stalled in every episode of five tight formations through random fields (0/250), with the
    rule 250/250 (docs/controller.md, "Robot–robot avoidance")."""
    given = s.controller.robot_safe_distance
    if given is not None:
        return float(given)
    gap = formation_body_gap(s)
    return float(min(ROBOT_SAFE_MAX, ROBOT_SAFE_SHARE * gap)) if gap > 0 else ROBOT_SAFE_MAX

(
    C_F,
    C_P,
    C_I,
    C_D,
    C_ALPHA,
    C_ZETA,
    R_SAFE,
    T_FORMATION,
    T_GROUP,
    T_AVOID,
    T_DIFFUSION,
    ALPHA_CONTINUOUS,
    ZETA_LEAK,
    TANGENTIAL,
    ANTI_WINDUP,
    ZETA_MAX,
    DIRECT,
    ROBOT_SAFE,
    GROUP_PRIORITY,
    D_TAU,
    CENTROID,
    K_CONSENSUS,
    ACT_ENABLED,
    DEADZONE,
    MIN_SPEED,
    MAX_SPEED,
    MAX_ACCEL,
    S_WIDTH,
    DT,
    RADIUS,
    GOAL_TOL,
    SETTLE,
    FORM_TOL,
    STALL_TIME,
    STALL_PROGRESS,
    REF_SPEED,
    LOOKAHEAD,
    WAYPOINT_RADIUS,
    IDENT_GAIN,
    TAKEOVER,
    N_PARAMS,
) = range(41)

CENTROID_SOURCES = {"coordinator": 0, "local": 1, "consensus": 2}


@dataclass(frozen=True)
class Fixes:
    """The changes over the equations as written (0 / False = as in the thesis)."""

    alpha_continuous: bool
    zeta_leak: float
    tangential: float
    anti_windup: float
    zeta_max: float
    direct: float
    robot_avoidance: bool
    group_priority: bool
    sampled_gain: float
    lag_gain: float


THESIS_FIXES = Fixes(
    alpha_continuous=False,
    zeta_leak=0.0,
    tangential=0.0,
    anti_windup=0.0,
    zeta_max=0.0,
    direct=0.0,
    robot_avoidance=False,
    group_priority=False,
    sampled_gain=0.0,
    lag_gain=0.0,
)
DEFAULT_FIXES = Fixes(
    alpha_continuous=True,
    zeta_leak=0.5,
    tangential=1.0,
    anti_windup=1.0,
    zeta_max=0.0,
    direct=1.0,
    robot_avoidance=True,
    group_priority=False,
    # the sampled-data bound of control.gains: inactive where the neighbours' positions reach the
    # formation term every sim.dt (c_f <= 1/(2 dt d_i) = 25/s for the thesis square), active for a
    # scan-rate loop and for the ROS agent's control period plus link latency
    sampled_gain=1.0,
    # the plant-lag bound of control.gains: inactive in the 2D engines (no lag), c_f <= 1/(8 tau d_i)
    # = 3.125/s for the square in MuJoCo (tau = 20 kg / 1000 N s/m = 0.02 s)
    lag_gain=1.0,
)


def resolve_fixes(controller: ControllerConfig) -> Fixes:
    """The variant's fixes, each overridable by ``controller.fixes.<name>`` in the scenario."""
    base = THESIS_FIXES if controller.variant == "thesis" else DEFAULT_FIXES
    f = controller.fixes
    return Fixes(
        alpha_continuous=base.alpha_continuous if f.alpha_continuous is None else bool(f.alpha_continuous),
        zeta_leak=base.zeta_leak if f.zeta_leak is None else float(f.zeta_leak),
        tangential=base.tangential if f.tangential is None else float(f.tangential),
        anti_windup=base.anti_windup if f.anti_windup is None else float(f.anti_windup),
        zeta_max=base.zeta_max if f.zeta_max is None else float(f.zeta_max),
        direct=base.direct if f.direct is None else float(f.direct),
        robot_avoidance=base.robot_avoidance if f.robot_avoidance is None else bool(f.robot_avoidance),
        group_priority=base.group_priority if f.group_priority is None else bool(f.group_priority),
        sampled_gain=base.sampled_gain if f.sampled_gain is None else float(f.sampled_gain),
        lag_gain=base.lag_gain if f.lag_gain is None else float(f.lag_gain),
    )


def build_params(scenario: Scenario) -> np.ndarray:
    """(N_PARAMS,) float64 parameter vector for the kernels from a validated scenario."""
    s = scenario
    c = s.controller
    g = c.gains
    fx = resolve_fixes(c)
    a = s.actuator
    p = np.zeros(N_PARAMS)
    p[C_F] = g.c_f
    p[C_P] = g.c_p
    p[C_I] = g.c_i
    # eq. 3.5 as printed has +c_D ρ (negative damping); see control.reactive.group_term
    p[C_D] = -g.c_d if c.variant == "thesis" else g.c_d
    p[C_ALPHA] = g.c_alpha
    # bounded for the comms delay by the one rule of control.gains (imported here: gains imports us)
    from omniform.control.gains import diffusion_gain

    p[C_ZETA] = diffusion_gain(s)
    p[R_SAFE] = c.safe_distance
    p[T_FORMATION] = float(c.terms.formation)
    p[T_GROUP] = float(c.terms.group)
    p[T_AVOID] = float(c.terms.avoidance)
    p[T_DIFFUSION] = float(c.terms.diffusion)
    p[ALPHA_CONTINUOUS] = float(fx.alpha_continuous)
    p[ZETA_LEAK] = fx.zeta_leak
    p[TANGENTIAL] = fx.tangential
    p[ANTI_WINDUP] = fx.anti_windup
    p[ZETA_MAX] = fx.zeta_max
    # with a payload the robots' own avoidance acts through the diffused ζ only (direct 0 unless the
    # scenario sets it): the team shares each push and avoids as one body (docs/transport.md)
    p[DIRECT] = 0.0 if s.payload is not None and c.fixes.direct is None else fx.direct
    p[GROUP_PRIORITY] = float(fx.group_priority)
    p[ROBOT_SAFE] = robot_safe_distance(s) if fx.robot_avoidance else 0.0
    p[D_TAU] = c.derivative_filter
    p[CENTROID] = CENTROID_SOURCES[c.centroid]
    p[K_CONSENSUS] = c.consensus_gain
    p[ACT_ENABLED] = float(a.enabled)
    p[DEADZONE] = a.deadzone
    p[MIN_SPEED] = a.min_speed
    p[MAX_SPEED] = a.max_speed
    p[MAX_ACCEL] = a.accel_limit
    p[S_WIDTH] = a.s_curve_width
    p[DT] = s.sim.dt
    p[RADIUS] = s.robots.radius
    p[GOAL_TOL] = s.goal.tolerance
    p[SETTLE] = s.success.settle_time
    p[FORM_TOL] = s.success.formation_tolerance
    p[STALL_TIME] = s.success.stall_limit
    p[STALL_PROGRESS] = s.success.stall_progress
    p[REF_SPEED] = s.goal.speed
    p[LOOKAHEAD] = 1.0
    p[WAYPOINT_RADIUS] = waypoint_radius(float(s.goal.tolerance))
    p[IDENT_GAIN] = identify_gain(s)
    p[TAKEOVER] = math.inf  # armed by simulation.compile (planning.takeover)
    return p


def identify_gain(scenario: Scenario) -> float:
    """The identification manoeuvre's gain (1/s; ``control.reactive.step``): with scan-based
    sensing a robot that has identified none of its graph neighbours adds k·(p*_i − p*_cen) to its
    command, k = ``sensing.perception.identify_speed`` / max_j ‖p*_j − p*_cen‖ (the formation's
    configuration, known to every robot), so the teammates drift apart each along its own ray and
    their motions differ; 0 with ideal sensing, a one-robot team or ``identify_speed`` 0."""
    s = scenario
    speed = float(s.sensing.perception.identify_speed)
    if s.sensing.mode != "lidar" or speed <= 0.0 or s.n_robots < 2:
        return 0.0
    d = np.asarray(s.formation.positions, dtype=np.float64)
    reach = float(np.max(np.hypot(*(d - d.mean(axis=0)).T)))
    return speed / reach if reach > 0.0 else 0.0


def waypoint_radius(tolerance: float) -> float:
    """How close (m) the centroid must come to an intermediate waypoint for it to count as passed
    in the run summary (``waypoints_missed``, failure ``waypoint``): max(2·goal.tolerance, 0.25 m).

    Twice the goal tolerance, because a formation may round a corner instead of stopping on it;
    at least 0.25 m so that a tight goal tolerance does not demand more than the DWA's decision
    period and braking allow at a corner.
    """
    return max(2.0 * float(tolerance), 0.25)
