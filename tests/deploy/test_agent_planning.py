"""The ROS 2 agents follow the simulators' planned reference when the planner engages (hexagon-field
plans by default since `planning.enabled: auto`; before, the agents drove the straight line and
stalled at 30 s with distance errors of 0.13–0.59 m), with the formation's scale and rotation
along it where the formation squeezes through (hexagon-field halves its size through the field)."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.core import AgentCore
from omniform.simulation.compile import compile_scenario, planned_reference_path
from omniform.simulation.engine import run_batch


def test_agents_use_the_engines_planned_path() -> None:
    s = load_scenario("hexagon-field")
    planned = planned_reference_path(s)
    assert planned is not None and len(planned) > 2
    np.testing.assert_array_equal(planned, compile_scenario(s).ref_path)  # what the engines follow
    assert planned.shape[1] == 4 and planned[:, 2].min() == 0.5  # (x, y, scale, rotation)
    core = AgentCore(s, AgentSettings(robot=3))
    np.testing.assert_array_equal(core.path, planned[:, :2])
    np.testing.assert_array_equal(core.agent._path, planned)  # the law follows the squeeze too
    # ... and its scan tracker no longer looks for unseen teammates where the designed shape has them
    assert core.scan.acquire is False
    rigid = load_scenario("hexagon-field", ["planning.squeeze=false"])
    assert AgentCore(rigid, AgentSettings(robot=3)).scan.acquire
    # an agent senses by lidar: its plan is the lidar team's, which does not turn (narrow-gate's line
    # goes round the wall there, where the ideal-sensing simulators turn it through the gate)
    gate = load_scenario("narrow-gate")
    assert compile_scenario(gate).ref_path.shape[1] == 4
    assert AgentCore(gate, AgentSettings(robot=1)).agent._path.shape[1] == 2
    # a scenario whose straight line is free plans nothing: the goal points as given
    assert planned_reference_path(load_scenario("exp1-square")) is None
    assert planned_reference_path(load_scenario("hexagon-field", ["controller.type=dwa"])) is None


def test_agents_reach_the_goal_along_the_plan() -> None:
    from tests.deploy.test_agent_core import _loop

    # the footprint's path round the field, the formation as designed all the way
    sim, _ = _loop(load_scenario("hexagon-field", ["planning.squeeze=false"]))
    res = sim.result()
    assert res.success, res.failure
    assert max(res.distance_rmse_to_robot0) < 0.02


def test_agents_squeeze_through_as_the_engines_do() -> None:
    from tests.deploy.test_agent_core import _loop

    s = load_scenario("hexagon-field")
    sim, _ = _loop(s)
    res = sim.result()
    assert res.success, res.failure
    kernel = run_batch(s, episodes=1, seed=0, log_episodes=(), engine="kernel").results[0]
    # straight through the field at half size (round it took 69.5 s), like the kernel
    assert res.time_to_goal == pytest.approx(kernel.time_to_goal, rel=0.05)
    # the distance errors to robot 0 are the squeeze's own (the shape was halved on purpose)
    np.testing.assert_allclose(res.distance_rmse_to_robot0, kernel.distance_rmse_to_robot0, atol=0.05)
