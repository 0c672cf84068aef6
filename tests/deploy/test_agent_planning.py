"""The ROS 2 agents follow the simulators' planned reference when the planner engages (hexagon-field
plans by default since `planning.enabled: auto`; before, the agents drove the straight line and
stalled at 30 s with distance errors of 0.13–0.59 m)."""

from __future__ import annotations

import numpy as np

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.core import AgentCore
from omniform.simulation.compile import compile_scenario, planned_reference_path


def test_agents_use_the_engines_planned_path() -> None:
    s = load_scenario("hexagon-field")
    planned = planned_reference_path(s)
    assert planned is not None and len(planned) > 2
    np.testing.assert_array_equal(planned, compile_scenario(s).ref_path)  # what the engines follow
    core = AgentCore(s, AgentSettings(robot=3))
    np.testing.assert_array_equal(core.path, planned)
    # a scenario whose straight line is free plans nothing: the goal points as given
    assert planned_reference_path(load_scenario("exp1-square")) is None
    assert planned_reference_path(load_scenario("hexagon-field", ["controller.type=dwa"])) is None


def test_agents_reach_the_goal_along_the_plan() -> None:
    from tests.deploy.test_agent_core import _loop

    sim, _ = _loop(load_scenario("hexagon-field"))
    res = sim.result()
    assert res.success, res.failure
    assert max(res.distance_rmse_to_robot0) < 0.02
