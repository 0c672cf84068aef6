"""Parameters of the Dynamic Window Approach (``controller.dwa``) and the global planner (``planning``).

Thesis §3.2 (eq. 3.12–3.14) and §4.2.4 (C-space of the formation). Units: metres, seconds,
radians. Every default is documented with its unit; ``null`` means "derived", as stated per field.

The formation *footprint* is the disc that covers every robot body around the formation centroid;
``null`` derives it from the desired positions: max_i ‖p*_i − mean(p*)‖ + robots.radius (the
thesis' 0.8 m square with 0.29 m bodies gives 0.86 m; the thesis used 0.9 m).
"""

from __future__ import annotations

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from .common import Bool, Int, Num, Point, StrictModel, fmt_num, problem, short_repr
from .limits import MAX_COSTMAP_SIDE, MAX_DWA_MEMORY_FRAMES, MAX_DWA_SAMPLES, MAX_DWA_WORK, MAX_PLAN_CELLS

#: What the derived footprint adds around the outermost robot body (m).
FOOTPRINT_MARGIN = 0.0


class DWAWeightsConfig(StrictModel):
    """Weights of the DWA objective (``controller.dwa.weights``), all >= 0 (dimensionless).

    Every term is normalised to about [0, 1] before weighting (docs/controller.md), so the weights
    compare directly. The first four are eq. 3.13, G = c_σ (c_κ heading + c_β clearance + c_λ
    velocity), written as a cost to minimise; the rest are the cost terms of thesis §3.2.
    """

    sigma: Num = Field(default=1.0, ge=0, description="c_sigma, scale of the eq. 3.13 sum; default 1.")
    heading: Num = Field(
        default=0.6,
        ge=0,
        description="c_kappa: angle between the rollout's final direction of travel and the direction "
        "to the target, / pi (toward a waypoint or the goal within reach: the direction driven now and "
        "the target seen from the centroid); default 0.6.",
    )
    clearance: Num = Field(
        default=0.4,
        ge=0,
        description="c_beta: 1 - min(clearance, clearance_max) / clearance_max over the rollout; "
        "default 0.4.",
    )
    velocity: Num = Field(
        default=0.5,
        ge=0,
        description="c_lambda: |speed - target speed| / max_speed, target = min(max_speed, "
        "sqrt(2 a d_goal)) so the formation brakes into the goal (into a waypoint sqrt(a d / 2)); "
        "default 0.5.",
    )
    oscillation: Num = Field(
        default=0.2,
        ge=0,
        description="Direction reversal against the previous command, (1 - cos angle) / 2, plus a "
        "sign flip of omega, plus 0.5 |omega| / max_omega; default 0.2.",
    )
    obstacle: Num = Field(
        default=0.5,
        ge=0,
        description="Costmap cost exp(-obstacle_decay * clearance), maximum over the rollout "
        "(colliding rollouts are discarded by eq. 3.12); default 0.5.",
    )
    goal_front: Num = Field(
        default=0.0,
        ge=0,
        description="Distance from the rollout's front point to the target, / rollout reach; "
        "default 0 (the heading term covers it).",
    )
    alignment: Num = Field(
        default=0.3,
        ge=0,
        description="Distance from the rollout's front point to the planned path, / path_scale; "
        "default 0.3 (only with a path).",
    )
    path: Num = Field(
        default=0.6,
        ge=0,
        description="Distance from the rollout's end point to the planned path, / path_scale; "
        "default 0.6 (only with a path).",
    )
    goal: Num = Field(
        default=1.0,
        ge=0,
        description="Change of the cost-to-go along the reference path (remaining path from the nearest "
        "path point plus the distance to it) over the rollout, / rollout reach; the path is cut at the "
        "next waypoint not yet reached; default 1.",
    )
    agreement: Num = Field(
        default=3.0,
        ge=0,
        description="Distance of the sample's velocity from the mean of the graph neighbours' broadcast "
        "DWA velocities beyond one window step (max_accel x period), / max_speed, once that mean exceeds "
        "0.05 m/s (at rest it would hold everyone still; within the window it would be an inertia that "
        "outweighs the goal); default 3 (0 = robots decide alone).",
    )


class DWAConfig(StrictModel):
    """The Dynamic Window Approach (``controller.dwa``, used when ``controller.type: dwa``).

    Every robot runs it for the formation *centroid* with the formation's footprint, from its own
    observations only, and adds its own formation term: u_i = u_i^f + u_i^dwa (eq. 3.14).
    """

    samples: tuple[Int, Int, Int] = Field(
        default=(10, 10, 10),
        description="Lattice of velocity samples [n_vx, n_vy, n_omega] over the dynamic window: n_vx x "
        "n_vy points across the square around the current velocity, of which those inside the window "
        "disc (about 61 of 100) and the speed limit are kept, each with n_omega turn rates, plus the "
        "current velocity and (when reachable) the stop; default [10, 10, 10] = 610 + 20 samples. "
        "At most 100000 lattice samples.",
    )
    horizon: Int = Field(
        default=20,
        ge=1,
        description="Rollout steps; samples x horizon is at most 10^6 rollout steps per decision; "
        "default 20.",
    )
    dt: Num = Field(default=0.1, gt=0, description="Rollout step (s); default 0.1 (2 s horizon).")
    period: Num = Field(
        default=0.1,
        gt=0,
        description="Time between DWA decisions (s), also the window's reach time; the formation term "
        "is updated every simulation step; default 0.1.",
    )
    max_speed: Num | None = Field(
        default=None, gt=0, description="Speed limit of the samples (m/s); default null = actuator.max_speed."
    )
    max_accel: Num | None = Field(
        default=None,
        gt=0,
        description="Translational acceleration limit (m/s^2) of the window and of eq. 3.12; "
        "default null = actuator.max_accel.",
    )
    max_omega: Num = Field(
        default=0.8, ge=0, description="Angular speed limit of the samples (rad/s); default 0.8."
    )
    max_alpha: Num = Field(default=2.0, gt=0, description="Angular acceleration limit (rad/s^2); default 2.")
    footprint: Num | None = Field(
        default=None,
        gt=0,
        description="Radius of the formation footprint around the centroid (m); default null = "
        "derived from the formation (module docstring).",
    )
    costmap_size: Num = Field(
        default=6.0,
        gt=0,
        description="Side of the local costmap centred on the centroid estimate (m); it must hold the "
        "footprint plus a rollout's reach (0.86 + 1.4 m with the defaults); default 6.",
    )
    costmap_resolution: Num = Field(
        default=0.05,
        gt=0,
        description="Cell size of the local costmap (m), at least costmap_size / 1000; default 0.05.",
    )
    obstacle_model: str = Field(
        default="lines",
        pattern="^(lines|points)$",
        description="How a sensed obstacle point enters the costmap: lines (it is the closest point of a "
        "convex obstacle, which lies entirely beyond the line through it normal to the robot's view: "
        "that support line is marked) | points (the point alone, for dense scans); default lines.",
    )
    obstacle_memory: Num = Field(
        default=1.0,
        ge=0,
        description="How long a robot keeps the obstacle points it sensed at earlier decisions in its "
        "costmap (s), placed by its own odometry, so a teammate that hides an obstacle for a moment "
        "does not erase it; at most 1000 periods; default 1 (0 = the current observation only).",
    )
    obstacle_prediction: Num = Field(
        default=2.0,
        ge=0,
        description="Look-ahead for moving obstacles (s): a sensed point that came toward the robot since "
        "the last decision (speed along its normal) is swept that far ahead in the costmap; static "
        "obstacles do not move along their normal; default 2 (0 = treat every obstacle as static).",
    )
    clearance_max: Num = Field(
        default=1.0, gt=0, description="Clearance beyond which the clearance term is 0 (m); default 1."
    )
    obstacle_decay: Num = Field(
        default=4.0, gt=0, description="Decay rate of the obstacle cost with clearance (1/m); default 4."
    )
    forward_point: Num = Field(
        default=0.4,
        ge=0,
        description="Distance of the front point ahead of the rollout end, along its direction of travel "
        "(m), for the goal-front and alignment terms; default 0.4.",
    )
    lookahead: Num = Field(
        default=1.5,
        gt=0,
        description="Distance along the planned path from the centroid's nearest path point to the "
        "heading target (m), never beyond the next waypoint not yet reached; default 1.5.",
    )
    path_scale: Num = Field(
        default=0.5, gt=0, description="Path distance at which the path terms reach 1 (m); default 0.5."
    )
    weights: DWAWeightsConfig = Field(
        default_factory=DWAWeightsConfig, description="Objective weights (see DWAWeightsConfig)."
    )

    @model_validator(mode="after")
    def _check(self) -> DWAConfig:
        for k, n in enumerate(self.samples):
            if n < 1:
                raise problem(f"samples[{k}]", f"must be >= 1 (got {n})")
        if self.samples[0] * self.samples[1] < 2:
            raise problem("samples", "needs at least 2 translational samples (n_vx * n_vy >= 2)")
        if self.n_samples > MAX_DWA_SAMPLES:
            raise problem(
                "samples",
                f"n_vx * n_vy * n_omega = {fmt_num(self.n_samples)}; at most {MAX_DWA_SAMPLES} per decision",
            )
        if self.n_samples * self.horizon > MAX_DWA_WORK:
            raise problem(
                "horizon",
                f"{fmt_num(self.horizon)} steps x {fmt_num(self.n_samples)} samples = "
                f"{fmt_num(self.n_samples * self.horizon)} rollout steps per decision; at most "
                f"{MAX_DWA_WORK:.0e} (fewer samples or a shorter horizon, with a longer dt for the same "
                "look-ahead)",
            )
        side = self.costmap_size / self.costmap_resolution
        if side > MAX_COSTMAP_SIDE:
            raise problem(
                "costmap_resolution",
                f"costmap_size / costmap_resolution = {side:.3g} cells per side; at most {MAX_COSTMAP_SIDE} "
                f"(every robot holds three such maps); use a resolution >= "
                f"{fmt_num(self.costmap_size / MAX_COSTMAP_SIDE)} m",
            )
        frames = self.obstacle_memory / self.period
        if frames > MAX_DWA_MEMORY_FRAMES:
            raise problem(
                "obstacle_memory",
                f"{fmt_num(self.obstacle_memory)} s is {frames:.3g} decision periods; at most "
                f"{MAX_DWA_MEMORY_FRAMES}",
            )
        if self.costmap_size < 10 * self.costmap_resolution:
            raise problem(
                "costmap_size",
                f"must be at least 10 cells ({fmt_num(self.costmap_size)} m < 10 * "
                f"{fmt_num(self.costmap_resolution)} m)",
            )
        return self

    @property
    def n_samples(self) -> int:
        """Number of lattice samples n_vx · n_vy · n_omega."""
        return self.samples[0] * self.samples[1] * self.samples[2]


class PlanningConfig(StrictModel):
    """Global planning (scenario key ``planning``, thesis §4.2.4 and §6.1).

    An occupancy grid of the world (with ``sensing.mode: lidar``: of the obstacle points the robots
    have seen), inflated by the formation footprint (the C-space of Fig. 4.4), and a shortest path
    for the formation centroid from the start to the goal (through every waypoint), re-planned when
    the map changes. The path feeds DWA's path and goal terms; with ``enabled`` it is also the
    moving reference of the reactive controller's group term. No path: the episode ends with
    ``failure: "unreachable"``.
    """

    enabled: bool | str = Field(
        default="auto",
        description="true | false | auto. true: always plan; false: never (DWA then uses the straight "
        "line to the goal and the reactive group term tracks the goal or waypoints directly); auto "
        "(default): plan only when the straight line from the start centroid through the goal points "
        'is blocked for the formation footprint (planning.engage, docs/scenarios.md "Planning that '
        'engages by itself").',
    )
    algorithm: str = Field(
        default="dijkstra",
        pattern="^(dijkstra|astar)$",
        description="dijkstra (NF1 cost-to-go field from the goal, path by steepest descent) | astar; "
        "both give shortest 8-connected paths; default dijkstra.",
    )
    resolution: Num = Field(default=0.1, gt=0, description="Grid cell size (m); default 0.1.")
    inflation: Num | None = Field(
        default=None,
        gt=0,
        description="C-space inflation radius (m); default null = the formation footprint "
        "(controller.dwa.footprint or its derived value).",
    )
    margin: Num = Field(
        default=0.0,
        ge=0,
        description="Extra clearance added to the inflation (m); default 0 (the grid already keeps "
        "resolution/sqrt(2) more).",
    )
    bounds: tuple[Point, Point] | None = Field(
        default=None,
        description="Grid corners [[x_min, y_min], [x_max, y_max]] (m); default null = the bounding box "
        "of starts, goal points and static obstacles, padded by `padding`.",
    )
    padding: Num = Field(default=3.0, ge=0, description="Padding of the derived bounds (m); default 3.")
    smooth: Bool = Field(
        default=True,
        description="Shorten the grid path by line-of-sight shortcuts in C-space; default true.",
    )
    replan_period: Num = Field(
        default=1.0,
        gt=0,
        description="How often a changed map (lidar mode) triggers re-planning (s); default 1.",
    )
    takeover: Num | None = Field(
        default=10.0,
        gt=0,
        description="With enabled: auto and the straight line free, the controller runs alone "
        "until its team makes no progress (success.stall_progress) for this long (s); then the planner "
        "takes over: a path from where the team is, on the static obstacles and the moving ones where "
        "they are then, becomes its reference (at most 3 times per episode; the reactive controller "
        "and the DWA, every engine). Only acts if shorter than success.stall_time. "
        "null = never; default 10.",
    )
    squeeze: Bool = Field(
        default=True,
        description="Let the reactive formation rotate and scale down (to min_scale) to pass an opening "
        "narrower than itself, and re-form behind it, when that path is shorter than the way around "
        "for the whole footprint (planning.squeeze, docs/scenarios.md \"Formations that squeeze "
        'through"); with a payload it turns only; not with DWA; default true.',
    )
    min_scale: Num = Field(
        default=0.5,
        gt=0,
        le=1,
        description="Smallest scale of the formation's desired offsets a squeeze may use (it never "
        "brings two robot bodies closer than controller.robot_safe_distance); default 0.5.",
    )

    @field_validator("enabled", mode="before")
    @classmethod
    def _enabled(cls, value: object) -> bool | str:
        if isinstance(value, bool) or value == "auto":
            return value
        raise PydanticCustomError(
            "planning_enabled", "must be true, false or auto, not {got}", {"got": short_repr(value)}
        )

    @model_validator(mode="after")
    def _check(self) -> PlanningConfig:
        if self.bounds is not None:
            (x0, y0), (x1, y1) = self.bounds
            if x1 <= x0 or y1 <= y0:
                raise problem("bounds", "needs x_max > x_min and y_max > y_min")
            cells = (x1 - x0) * (y1 - y0) / self.resolution**2
            if cells > MAX_PLAN_CELLS:
                raise problem(
                    "resolution",
                    f"gives {cells:.3g} cells; at most {MAX_PLAN_CELLS:.3g} (use a coarser grid)",
                )
        return self
