"""Section models of a scenario file (everything but ``world``; see ``obstacles.py``).

Units: metres, seconds, radians. Every field documents its default; the fields without a default
are ``robots.start``, ``formation.positions`` and ``goal`` (``position`` or ``waypoints``).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from .common import Bool, DropNoneModel, Int, Num, Point, StrictModel, fmt_num, problem
from .formation import FormationConfig as FormationConfig  # the formation section lives in formation.py
from .limits import MAX_EPISODES, MAX_ROBOTS, MAX_SEED, MAX_START_REDRAWS, MAX_STEPS
from .planning import DWAConfig
from .registered import ControllerName
from .safety import SafetyConfig
from .sensing import SensingConfig as SensingConfig  # the sensing section lives in sensing.py


class RobotsConfig(StrictModel):
    """The robots (scenario key ``robots``); robot i starts at ``start[i]``, indices from 0."""

    start: list[Point] = Field(
        min_length=2,
        max_length=MAX_ROBOTS,
        description="Start positions [[x, y], ...] (m), one per robot, 2 <= N <= 1000. Required "
        "unless start_centroid is given.",
    )
    start_centroid: Point | None = Field(
        default=None,
        description="Instead of start: the robots start in formation (formation.positions or "
        "formation.shape), its centroid at this point [x, y] (m); default null.",
    )
    start_noise_sd: Num = Field(
        default=0.0,
        ge=0,
        description="SD of Gaussian noise added to each start coordinate per episode (m); default 0. "
        "A draw that puts a body inside an obstacle or on another robot is redrawn.",
    )
    radius: Num = Field(
        default=0.0,
        ge=0,
        description="Body radius for collision checks (m); default 0 = point robots, and in MuJoCo "
        "(backend: mujoco) the circumradius of mujoco.body_size (docs/mujoco.md).",
    )
    max_start_redraws: Int = Field(
        default=1000,
        ge=1,
        le=MAX_START_REDRAWS,
        description="Maximum redraws of a noisy start per episode, 1..100000; default 1000.",
    )

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.start)


class GoalConfig(DropNoneModel):
    """Centroid goal (scenario key ``goal``): exactly one of ``position`` or ``waypoints``."""

    position: Point | None = Field(default=None, description="Centroid target [x, y] (m).")
    waypoints: list[Point] | None = Field(
        default=None,
        description="Centroid waypoints [[x, y], ...] (m), at least one; the centroid reference moves "
        "along them at `speed` and the last one is the final goal.",
    )
    tolerance: Num = Field(
        default=0.2, gt=0, description="Distance of the centroid to the final goal counted as reached (m)."
    )
    speed: Num = Field(
        default=0.3, gt=0, description="Speed of the moving centroid reference along the waypoints (m/s)."
    )

    @model_validator(mode="after")
    def _one_kind(self) -> GoalConfig:
        if (self.position is None) == (self.waypoints is None):
            raise problem("", "give exactly one of 'position' or 'waypoints'")
        if self.waypoints is not None and not self.waypoints:
            raise problem("waypoints", "needs at least one point")
        return self

    @property
    def final_goal(self) -> tuple[float, float]:
        """The final centroid target: ``position`` or the last waypoint."""
        if self.position is not None:
            return self.position
        assert self.waypoints is not None
        return self.waypoints[-1]

    @property
    def points(self) -> list[tuple[float, float]]:
        """All goal points in order (``[position]`` or the waypoints)."""
        return [self.position] if self.position is not None else list(self.waypoints or [])


class GainsConfig(StrictModel):
    """Controller gains (``controller.gains``), all >= 0."""

    c_f: Num = Field(default=10.0, ge=0, description="Formation gain c_f (1/s); default 10.")
    c_p: Num = Field(default=1.0, ge=0, description="Centroid proportional gain c_P (1/s); default 1.")
    c_i: Num = Field(default=0.9, ge=0, description="Centroid integral gain c_I (1/s^2); default 0.9.")
    c_d: Num = Field(
        default=0.0, ge=0, description="Centroid derivative gain c_D (dimensionless); default 0."
    )
    c_alpha: Num = Field(default=400.0, ge=0, description="Avoidance gain c_alpha (m^2/s^2); default 400.")
    c_zeta: Num = Field(default=10.0, ge=0, description="Diffusion gain c_zeta (1/s); default 10.")


class TermsConfig(StrictModel):
    """Switches for the terms of u_i = u^f + u^g + u^o (``controller.terms``); all default true."""

    formation: Bool = Field(default=True, description="Formation term u^f; default true.")
    group: Bool = Field(default=True, description="Group (centroid PID) term u^g; default true.")
    avoidance: Bool = Field(default=True, description="Obstacle avoidance term; default true.")
    diffusion: Bool = Field(
        default=True, description="Diffuse avoidance through zeta (else u^o = own alpha); default true."
    )


class FixesConfig(StrictModel):
    """Improvements over the thesis equations (``controller.fixes``); null = the variant's choice."""

    alpha_continuous: Bool | None = Field(
        default=None, description="Make alpha continuous (zero) at the safe distance; default null."
    )
    zeta_leak: Num | None = Field(
        default=None, ge=0, description="Leak rate of zeta (1/s), >= 0; default null."
    )
    tangential: Num | None = Field(
        default=None,
        ge=0,
        description="Share of alpha turned tangential toward the goal side (dimensionless), >= 0; "
        "default null.",
    )
    anti_windup: Num | None = Field(
        default=None,
        gt=0,
        description="Clamp on |gamma|, the centroid error integral (m*s), > 0; default null.",
    )
    zeta_max: Num | None = Field(default=None, gt=0, description="Clamp on |zeta| (m/s), > 0; default null.")
    direct: Num | None = Field(
        default=None,
        ge=0,
        description="Share of the robot's own u_alpha added directly to u_i^o = zeta_i (dimensionless), "
        ">= 0; default null.",
    )
    robot_avoidance: Bool | None = Field(
        default=None,
        description="Treat other robots' bodies within controller.robot_safe_distance as obstacles "
        "(not diffused); default null.",
    )
    group_priority: Bool | None = Field(
        default=None,
        description="Scale the group term down first when the command exceeds actuator.max_speed, so "
        "formation and avoidance keep their authority; default null.",
    )
    sampled_gain: Num | None = Field(
        default=None,
        ge=0,
        description="kappa of the sampled-data limit on the formation gain, c_f <= kappa / (2 T d_i) "
        "for the period T at which the neighbours' positions reach the formation term (sim.dt, the "
        "scan period with scan sensing and no motion broadcast, the ROS agent's control period plus "
        "latency) and own weighted degree d_i (0 = no limit); default null (1 in the default "
        "variant, 0 in thesis).",
    )
    lag_gain: Num | None = Field(
        default=None,
        ge=0,
        description="kappa of the plant-lag limit on the formation gain, c_f <= kappa / (8 tau d_i) for "
        "the plant's velocity response time tau (MuJoCo: mujoco.body_mass / mujoco.servo_gain; 0 in "
        "the 2D engines) and own weighted degree d_i: kappa 1 damps the fastest formation mode "
        "critically (0 = no limit); default null (1 in the default variant, 0 in thesis).",
    )


class ControllerConfig(StrictModel):
    """The controller (scenario key ``controller``)."""

    type: ControllerName = Field(
        default="reactive",
        description="A registered controller: reactive | dwa | one a plugin registers; default reactive.",
    )
    variant: Literal["default", "thesis"] = Field(
        default="default", description="default (best measured) | thesis (equations as written)."
    )
    gains: GainsConfig = Field(default_factory=GainsConfig, description="Gains (see GainsConfig).")
    safe_distance: Num = Field(default=0.5, gt=0, description="Avoidance radius R_safe (m); default 0.5.")
    robot_safe_distance: Num | None = Field(
        default=None,
        gt=0,
        description="Distance between robot bodies (m) below which robots avoid each other "
        "(with fixes.robot_avoidance); default null = min(0.3, 0.9 x the least gap between two "
        "robot bodies in the desired formation), so the push is zero in the formation itself "
        "(control.params.robot_safe_distance).",
    )
    centroid: Literal["coordinator", "local", "consensus"] = Field(
        default="coordinator",
        description="How a robot knows the centroid: coordinator (thesis eq. 3.5) | local | consensus.",
    )
    consensus_gain: Num = Field(
        default=10.0, gt=0, description="Gain of the consensus centroid estimator (1/s); default 10."
    )
    derivative_filter: Num = Field(
        default=0.1, gt=0, description="Time constant of the filter on rho = de/dt (s); default 0.1."
    )
    terms: TermsConfig = Field(default_factory=TermsConfig, description="Term switches (see TermsConfig).")
    fixes: FixesConfig = Field(default_factory=FixesConfig, description="Fixes (see FixesConfig).")
    dwa: DWAConfig = Field(
        default_factory=DWAConfig, description="DWA parameters, used with type dwa (see DWAConfig)."
    )
    safety: SafetyConfig = Field(
        default_factory=SafetyConfig, description="Safety filter on every command (see SafetyConfig)."
    )


#: Default simulation step (s).
DEFAULT_DT = 0.01


class SimConfig(StrictModel):
    """Simulation settings (scenario key ``sim``)."""

    dt: Num = Field(
        default=DEFAULT_DT, gt=0, description="Time step (s); t_max / dt is at most 10^7 steps; default 0.01."
    )
    t_max: Num = Field(default=300.0, gt=0, description="Horizon (s), >= dt; default 300.")
    seed: Int = Field(default=0, ge=0, le=MAX_SEED, description="Base random seed, 0..2^62; default 0.")
    episodes: Int = Field(
        default=1, ge=1, le=MAX_EPISODES, description="Number of Monte-Carlo episodes, 1..10^7; default 1."
    )
    log_every: Int = Field(
        default=10, ge=1, le=MAX_STEPS, description="Steps between logged samples, 1..10^7; default 10."
    )

    @model_validator(mode="after")
    def _horizon(self) -> SimConfig:
        if self.t_max < self.dt:
            raise problem("t_max", f"must be >= dt ({fmt_num(self.t_max)} < {fmt_num(self.dt)})")
        steps = self.t_max / self.dt
        if steps > MAX_STEPS:
            # blame the horizon when even the default step could not cover it, else the step
            key = "t_max" if self.t_max > MAX_STEPS * DEFAULT_DT else "dt"
            raise problem(
                key,
                f"t_max / dt = {fmt_num(self.t_max)} / {fmt_num(self.dt)} = {steps:.3g} steps per episode; "
                f"at most {MAX_STEPS:.0e} (a shorter t_max or a larger dt)",
            )
        return self

    @property
    def n_steps(self) -> int:
        """Number of steps to cover ``t_max`` (``ceil(t_max / dt)``, robust to rounding)."""
        return max(1, math.ceil(self.t_max / self.dt - 1e-9))


class SuccessConfig(StrictModel):
    """Success criteria (scenario key ``success``, SPEC §5)."""

    formation_tolerance: Num = Field(
        default=0.1, gt=0, description="Maximum formation error at the goal (m); default 0.1."
    )
    settle_time: Num = Field(
        default=1.0, ge=0, description="Time the centroid must stay within tolerance (s); default 1."
    )
    stall_time: Num | None = Field(
        default=30.0,
        gt=0,
        description="Time without progress before the episode ends as 'stalled' (s), > 0; null = no "
        "stall stop (every unfinished episode runs to sim.t_max, as the thesis' fixed 300 s runs did); "
        "default 30.",
    )
    stall_progress: Num = Field(
        default=0.1,
        gt=0,
        description="Improvement of the best centroid-to-goal distance needed within stall_time (m); "
        "default 0.1.",
    )

    @property
    def stall_limit(self) -> float:
        """``stall_time`` as a number (s): ``inf`` when there is no stall stop (null)."""
        return math.inf if self.stall_time is None else float(self.stall_time)
