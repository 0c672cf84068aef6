"""DWAController (control/dwa/batch.py): the episodes of one batch do not act on each other."""

from __future__ import annotations

import numpy as np

from omniform.config import load_scenario
from omniform.control.dwa import step as S  # noqa: N812
from omniform.control.dwa.batch import DWAController
from omniform.core.types import Observation, Odometry, Setup
from omniform.planning.planner import PlannedPath
from omniform.simulation.compile import compile_scenario


class FixedPlanner:
    """A planner that asks for a new plan or not, and plans the straight lines through the goals."""

    def __init__(self, replan: bool) -> None:
        self.replan = replan

    def observe(self, points: np.ndarray) -> bool:
        return False

    def needs_replan(self) -> bool:
        return self.replan

    def plan(self, start: np.ndarray, goals: np.ndarray) -> PlannedPath:
        return PlannedPath.from_points(np.vstack([start[None], goals]))


def test_a_replan_restarts_the_path_progress_of_its_own_episode_only() -> None:
    # lidar sensing with the planner: each episode plans on the map its robots saw. Before, a new
    # plan in any episode put every running episode's robots back to the start of their paths.
    s = load_scenario("exp3-corridor", ["controller.type=dwa", "sensing.mode=lidar", "sim.t_max=1"])
    c = compile_scenario(s)
    n = len(c.start)
    starts = np.stack([c.start, c.start])
    ctrl = DWAController(Setup(s, c, starts, [0, 1]))
    assert ctrl.observed_map
    ctrl.planners = [FixedPlanner(False), FixedPlanner(True)]
    ctrl.state[..., S.S_PATH] = 1.5
    odom = Odometry(starts.copy(), np.zeros_like(starts), np.zeros((2, n)))
    obs = Observation.empty(2, n, c.nbr.shape[1], 1, n - 1)
    ctrl.centroids[:] = starts.mean(axis=1)[:, None]
    first = ctrl.planned_path(0)
    ctrl._replan(0, odom, obs, np.ones(2, dtype=bool))
    assert list(ctrl.replans) == [1, 2]
    assert np.all(ctrl.state[0, :, S.S_PATH] == 1.5)
    assert np.all(ctrl.state[1, :, S.S_PATH] == 0.0)
    assert np.array_equal(ctrl.planned_path(0), first)
    assert len(ctrl.planned_path(1)) == 2 and tuple(ctrl.planned_path(1)[-1]) == tuple(s.goal.final_goal)
