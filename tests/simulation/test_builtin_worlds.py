"""The built-in experiment worlds behave as documented with the reactive controller (ideal sensing):
the thesis' experiments succeed at or below the thesis Table 5.3 distance RMSE, the doorway and the
moving obstacles are passed, and the concave trap and the maze stall where the geometry says without
the planner, and are passed with the default ``planning.enabled: auto``, which plans for them."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.experiments.compare import THESIS_TABLE_5_3
from omniform.simulation.engine import run_batch

EPISODES = 6


@pytest.mark.parametrize("name", sorted(THESIS_TABLE_5_3))
def test_thesis_experiments_succeed_within_table_5_3(name: str) -> None:
    batch = run_batch(load_scenario(name), episodes=EPISODES, seed=100)
    assert all(r.success for r in batch.results), [r.failure for r in batch.results]
    rmse = np.mean([r.distance_rmse_to_robot0 for r in batch.results], axis=0)
    thesis = np.array([v[0] for v in THESIS_TABLE_5_3[name]])
    assert np.all(rmse <= thesis), (rmse, thesis)
    # no collision ever, and the final formation is within the 5 cm tolerance
    assert all(r.min_robot_separation > 2 * 0.29 for r in batch.results)
    assert all(r.final_formation_error <= 0.05 for r in batch.results)


@pytest.mark.parametrize("name", ["doorway", "crossing"])
def test_reactive_passes_the_doorway_and_the_moving_obstacles(name: str) -> None:
    s = load_scenario(name)
    batch = run_batch(s, episodes=EPISODES, seed=100)
    assert all(r.success for r in batch.results), [r.failure for r in batch.results]
    assert all(r.min_obstacle_clearance is not None and r.min_obstacle_clearance > 0 for r in batch.results)


NO_PLANNER = ["planning.enabled=false"]


def test_u_trap_stalls_inside_the_u() -> None:
    batch = run_batch(load_scenario("u-trap", NO_PLANNER), episodes=EPISODES, seed=100)
    for r in batch.results:
        assert r.failure == "stalled"
        assert r.failure_position is not None and r.failure_time is not None
        x, y = r.failure_position
        # the U spans x = 4 .. 7, |y| <= 2 and opens towards the start: the centroid is caught inside
        assert 4.0 < x < 7.0 and abs(y) < 2.0
        assert r.failure_time < load_scenario("u-trap").sim.t_max


def test_maze_stalls_at_the_first_wall() -> None:
    batch = run_batch(load_scenario("maze", NO_PLANNER), episodes=EPISODES, seed=100)
    for r in batch.results:
        assert r.failure == "stalled"
        assert r.failure_position is not None
        x, y = r.failure_position
        # in front of the inner wall at x = 4 (closed for y < 1.5), not through its opening
        assert 2.0 < x < 4.0 and y < 1.5


@pytest.mark.parametrize("name", ["u-trap", "maze", "narrow-gate"])
def test_the_default_plans_past_the_trap_the_maze_and_the_gate(name: str) -> None:
    batch = run_batch(load_scenario(name), episodes=EPISODES, seed=100)
    # narrow-gate: the line turns to pass the gate (planning.squeeze) rather than go round the wall
    want = "squeeze" if name == "narrow-gate" else "line blocked"
    assert batch.planning["engaged"] and batch.planning["reason"] == want
    assert all(r.success for r in batch.results), [(r.failure, r.failure_position) for r in batch.results]
