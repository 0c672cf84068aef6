"""omniform.config: scenario files (SPEC §3) — pydantic models, the loader and built-in scenarios.

Use :func:`load_scenario` (a built-in name or a YAML path, plus ``--set`` style overrides);
invalid input raises :class:`ScenarioError` with one path-named line per problem.
"""

from __future__ import annotations

from .scenario import (
    ActuatorConfig,
    CircleShape,
    ControllerConfig,
    FixesConfig,
    FormationConfig,
    GainsConfig,
    GoalConfig,
    MotionConfig,
    ObstacleConfig,
    Point,
    RobotModelConfig,
    RobotsConfig,
    Scenario,
    ScenarioError,
    SegmentShape,
    SensingConfig,
    SimConfig,
    SuccessConfig,
    TermsConfig,
    WorldConfig,
    apply_override,
    builtin_names,
    list_builtin,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
    scenario_hash,
    scenario_to_yaml,
)

__all__ = [
    "ActuatorConfig",
    "CircleShape",
    "ControllerConfig",
    "FixesConfig",
    "FormationConfig",
    "GainsConfig",
    "GoalConfig",
    "MotionConfig",
    "ObstacleConfig",
    "Point",
    "RobotModelConfig",
    "RobotsConfig",
    "Scenario",
    "ScenarioError",
    "SegmentShape",
    "SensingConfig",
    "SimConfig",
    "SuccessConfig",
    "TermsConfig",
    "WorldConfig",
    "apply_override",
    "builtin_names",
    "list_builtin",
    "load_scenario",
    "parse_yaml",
    "scenario_from_dict",
    "scenario_hash",
    "scenario_to_yaml",
]
