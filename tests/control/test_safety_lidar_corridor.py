"""The safety filter with the lidar in a corridor (exp4-narrow-corridor): the walls' cluster edges
are taken as static, so the filter never brakes the formation apart (before: 60–190 braking
robot-steps per episode and formation RMSE up to 0.2 m against the thesis' 0.027–0.041 m)."""

from __future__ import annotations

import pytest

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch

#: Table 5.3, exp4: the thesis' RMSE of robots 1, 2, 3 (m)
THESIS_EXP4 = (0.0412, 0.0331, 0.0270)


@pytest.mark.parametrize("backend, episodes", [("batch", 2), ("mujoco", 1)])
def test_no_braking_and_the_thesis_rmse_through_the_corridor(backend: str, episodes: int) -> None:
    s = load_scenario("exp4-narrow-corridor", [f"backend={backend}", "sensing.mode=lidar"])
    out = run_batch(s, episodes=episodes, log_episodes=())
    for r in out.results:
        assert r.success, r.failure
        assert r.extras["safety_braking"] == 0
        assert all(got < want for got, want in zip(r.distance_rmse_to_robot0, THESIS_EXP4, strict=True)), (
            r.distance_rmse_to_robot0
        )
