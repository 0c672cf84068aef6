"""Scenario configuration: models, loader and helpers (SPEC §3), in one import place.

>>> from omniform.config.scenario import load_scenario
>>> s = load_scenario("thesis-numerical", ["sim.episodes=5"])
>>> s.n_robots, s.sim.episodes
(4, 5)
"""

from __future__ import annotations

from .actuator import ActuatorConfig, RobotModelConfig
from .common import Point
from .errors import ScenarioError
from .loader import (
    apply_override,
    builtin_names,
    list_builtin,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
    scenario_hash,
    scenario_to_yaml,
)
from .models import (
    ControllerConfig,
    FixesConfig,
    FormationConfig,
    GainsConfig,
    GoalConfig,
    RobotsConfig,
    SensingConfig,
    SimConfig,
    SuccessConfig,
    TermsConfig,
)
from .obstacles import CircleShape, MotionConfig, ObstacleConfig, SegmentShape, WorldConfig
from .scenario_model import Scenario
from .sensing import LidarSensingConfig, PerceptionConfig

__all__ = [
    "ActuatorConfig",
    "CircleShape",
    "ControllerConfig",
    "FixesConfig",
    "FormationConfig",
    "GainsConfig",
    "GoalConfig",
    "LidarSensingConfig",
    "MotionConfig",
    "ObstacleConfig",
    "PerceptionConfig",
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
