"""The :class:`Scenario` model: one scenario file, fully validated (SPEC §3)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, Strict, model_validator

from .actuator import ActuatorConfig, RobotModelConfig
from .backend import MujocoConfig
from .checks import scenario_errors
from .common import Problem, StrictModel, dist, fmt_num, fmt_point, problems
from .comms import CommsConfig
from .formation import start_from_centroid
from .models import (
    ControllerConfig,
    FormationConfig,
    GoalConfig,
    RobotsConfig,
    SensingConfig,
    SimConfig,
    SuccessConfig,
)
from .obstacles import ObstacleConfig, WorldConfig
from .payload import PayloadConfig, capped_actuator
from .planning import PlanningConfig
from .random_obstacles import generate_circles
from .registered import BackendName

Str = Annotated[str, Strict()]


def positions_mismatch(n_positions: int, n_robots: int) -> Problem:
    """The problem reported when ``formation.positions`` and ``robots.start`` differ in length."""
    return (
        "formation.positions",
        f"has {n_positions} positions but robots.start has {n_robots} robots (one per robot)",
    )


def _bounding_disc(o: ObstacleConfig) -> tuple[tuple[float, float], float]:
    """(centre, radius) in m of a disc that contains the obstacle at t = 0."""
    if o.circle is not None:
        return o.circle.center, float(o.circle.radius)
    if o.polygon is not None:
        corners = list(o.polygon)
    else:
        assert o.segment is not None
        corners = [o.segment.from_, o.segment.to]
    c = o.reference_point
    # the relative margin covers the rounding of the distances the field is tested with
    return c, max(dist(c, p) for p in corners) * (1 + 1e-12)


def _comms_problems(s: Scenario) -> list[Problem]:
    """``comms.failures`` against the team: robots that exist, two survivors at least, a law that
    handles a death."""
    found: list[Problem] = []
    fails = s.comms.failures
    for k, f in enumerate(fails):
        if f.robot >= s.n_robots:
            found.append(
                (
                    f"comms.failures[{k}].robot",
                    f"is {f.robot}, but there are {s.n_robots} robots (0..{s.n_robots - 1})",
                )
            )
    if fails and s.n_robots - len(fails) < 2:
        found.append(
            ("comms.failures", f"{len(fails)} of {s.n_robots} robots fail: a formation needs two survivors")
        )
    if fails and s.controller.type != "reactive":
        found.append(
            (
                "comms.failures",
                f"robot failures are modelled for the reactive controller, not {s.controller.type!r}",
            )
        )
    return found


class Scenario(StrictModel):
    """A complete scenario. Only ``robots``, ``formation`` and ``goal`` are required.

    Cross-field rules: ``formation.positions`` has one entry per robot; no two desired positions
    closer than ``2 * robots.radius``; no two starts closer than ``2 * robots.radius``; with
    ``robots.start_noise_sd == 0`` no start body may touch an obstacle (at t = 0); then the
    physics checks of :func:`~omniform.config.checks.scenario_errors` (rates, the formation loop's
    stability, the goal, the planning grid; the DWA needs a finite acceleration limit).
    """

    name: Str = Field(default="unnamed", description="Scenario name; default the file or built-in name.")
    description: Str = Field(default="", description="Free text; the first line is a summary.")
    robots: RobotsConfig = Field(description="Robots (see RobotsConfig). Required.")
    formation: FormationConfig = Field(description="Formation and graph (see FormationConfig). Required.")
    goal: GoalConfig = Field(description="Centroid goal (see GoalConfig). Required.")
    world: WorldConfig = Field(default_factory=WorldConfig, description="Obstacles; default none.")
    controller: ControllerConfig = Field(default_factory=ControllerConfig, description="Controller.")
    actuator: ActuatorConfig = Field(default_factory=ActuatorConfig, description="Velocity profile.")
    robot: RobotModelConfig = Field(default_factory=RobotModelConfig, description="Mecanum base geometry.")
    sensing: SensingConfig = Field(default_factory=SensingConfig, description="Sensing mode.")
    sim: SimConfig = Field(default_factory=SimConfig, description="Simulation settings.")
    success: SuccessConfig = Field(default_factory=SuccessConfig, description="Success criteria.")
    planning: PlanningConfig = Field(
        default_factory=PlanningConfig, description="Global planning (see PlanningConfig); default auto."
    )
    backend: BackendName = Field(
        default="batch",
        description="Simulation backend, a registered plant: batch (2D engine) | mujoco (physics) | a "
        "plugin's; default batch.",
    )
    plugins: list[Str] = Field(
        default_factory=list,
        description="Python files (relative to the scenario file) or modules imported before the "
        "scenario is validated; they register parts (controllers, sensing, plants, obstacle shapes) "
        "the scenario names. Default none.",
    )
    mujoco: MujocoConfig = Field(
        default_factory=MujocoConfig, description="MuJoCo physics settings (see MujocoConfig)."
    )
    comms: CommsConfig = Field(
        default_factory=CommsConfig,
        description="Message loss, delay and robot failures between graph neighbours (see "
        "CommsConfig); default: every message arrives at once.",
    )
    payload: PayloadConfig | None = Field(
        default=None, description="A payload carried on top of the robots (see PayloadConfig); default none."
    )

    @model_validator(mode="before")
    @classmethod
    def _start_from_centroid(cls, data: Any) -> Any:
        return start_from_centroid(data)

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return len(self.robots.start)

    @property
    def summary(self) -> str:
        """First line of the description (or the empty string)."""
        return self.description.strip().splitlines()[0].strip() if self.description.strip() else ""

    @model_validator(mode="after")
    def _mujoco_body_radius(self) -> Scenario:
        """In MuJoCo the robots are chassis of ``mujoco.body_size``: a scenario that gives no
        ``robots.radius`` gets the chassis' circumradius (the controllers' body discs must cover
        the bodies that collide; with point robots 3 of 4 episodes of an 8-robot circle and a
        16-robot grid collided)."""
        if self.backend != "mujoco" or "radius" in self.robots.model_fields_set:
            return self
        robots = self.robots.model_copy(update={"radius": round(self.mujoco.body_circumradius, 6)})
        # the model is frozen; the section with the body's radius replaces the one read
        object.__setattr__(self, "robots", robots)
        return self

    @model_validator(mode="after")
    def _expand_random_obstacles(self) -> Scenario:
        spec = self.world.random_obstacles
        if spec is None or self.world.generated_count:
            return self
        fixed = [(*_bounding_disc(o), o.signed_distance) for o in self.world.obstacles]
        try:
            circles = generate_circles(spec, self.robots.start, self.robots.radius, self.goal.points, fixed)
        except ValueError as err:
            raise problems([("world.random_obstacles", str(err))]) from None
        # the model is frozen; the expanded world replaces the one read from the file
        object.__setattr__(self, "world", self.world.with_generated(circles))
        return self

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        found: list[Problem] = []
        n = self.n_robots
        m = self.formation.n
        if m != n:
            found.append(positions_mismatch(m, n))
        r = self.robots.radius
        if r > 0:
            pos = self.formation.positions
            for i in range(len(pos)):
                for j in range(i + 1, len(pos)):
                    d = dist(pos[i], pos[j])
                    if d < 2 * r:
                        found.append(
                            (
                                f"formation.positions[{j}]",
                                f"impossible formation: desired positions of robots {i} and {j} are "
                                f"{fmt_num(d)} m apart, less than 2*robots.radius = {fmt_num(2 * r)} m",
                            )
                        )
            starts = self.robots.start
            for i in range(n):
                for j in range(i + 1, n):
                    d = dist(starts[i], starts[j])
                    if d < 2 * r:
                        found.append(
                            (
                                f"robots.start[{j}]",
                                f"robots {i} and {j} start {fmt_num(d)} m apart, overlapping "
                                f"(less than 2*robots.radius = {fmt_num(2 * r)} m)",
                            )
                        )
        if self.robots.start_noise_sd == 0:
            for i, p in enumerate(self.robots.start):
                for k, obs in enumerate(self.world.obstacles):
                    if obs.signed_distance(p) - r <= 0:
                        what = "lies inside or on the boundary of" if r == 0 else "overlaps"
                        found.append(
                            (
                                f"robots.start[{i}]",
                                f"robot {i} at {fmt_point(p)} {what} world.obstacles[{k}] ({obs.kind})",
                            )
                        )
        found += _comms_problems(self)
        if not found:
            # the physics checks assume the lengths and the geometry above are consistent
            found = scenario_errors(self)
        if found:
            raise problems(found)
        return self

    @model_validator(mode="after")
    def _payload_accel_cap(self) -> Scenario:
        actuator = capped_actuator(self)
        if actuator is not None:
            # the model is frozen; the capped section replaces the one read (docs/transport.md)
            object.__setattr__(self, "actuator", actuator)
        return self
