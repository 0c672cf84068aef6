"""DWA on the thesis' experiment worlds, planning on and off, and an unreachable goal."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from omniform.config.scenario import load_scenario
from omniform.planning.engage import planning_engaged
from omniform.simulation.engine import run_batch

# thesis Table 5.3: RMSE of the distance of robots 2..4 to robot 1
TABLE_5_3 = {
    "exp1-square": (0.0138, 0.0190, 0.0111),
    "exp2-two-obstacles": (0.0138, 0.0195, 0.0109),
    "exp3-corridor": (0.0480, 0.0653, 0.0520),
    "exp4-narrow-corridor": (0.0412, 0.0331, 0.0270),
}


@pytest.mark.parametrize("name", sorted(TABLE_5_3))
def test_thesis_experiments_succeed_with_dwa(name: str) -> None:
    s = load_scenario(name, ["controller.type=dwa", "planning.enabled=true"])
    # ten episodes: exp2's third distance sits near the thesis value, a mean of fewer is too noisy
    r = run_batch(s, episodes=10)
    for e in r.results:
        assert e.success, (e.failure, e.failure_position)
        assert e.min_obstacle_clearance is None or e.min_obstacle_clearance > 0.0
        assert e.extras["planned_path_length"] > 0
    # Table 5.3 form, averaged over the episodes (one thesis run per experiment)
    mean = np.mean([e.distance_rmse_to_robot0 for e in r.results], axis=0)
    assert np.all(mean <= np.array(TABLE_5_3[name])), mean


@pytest.mark.parametrize("name", ["exp1-square", "exp2-two-obstacles"])
def test_dwa_in_lidar_mode_without_planner_reaches_the_goal(name: str) -> None:
    """The scenario files as built in (planner off) with lidar sensing: each robot's costmap holds
    only the closest point of every cluster it sees and its centroid estimate only its seen
    neighbours. Before the agreement term had its dead band, both stalled in every episode (ideal
    sensing too: the formation drove on past the goal)."""
    s = load_scenario(name, ["controller.type=dwa", "sensing.mode=lidar"])
    assert not planning_engaged(s)
    for e in run_batch(s, episodes=2).results:
        assert e.success, (e.failure, e.failure_position)
        assert e.min_obstacle_clearance is None or e.min_obstacle_clearance > 0.0
        assert e.time_to_goal is not None and e.time_to_goal < 40.0


def test_corridor_entrance_stalls_without_planning_and_says_where() -> None:
    # the DWA alone (no safety filter) stops at the corridor's entrance, and the stall says where;
    # with the filter's tighter clearance it gets through (34.2 s, measured)
    dwa_alone = ["controller.type=dwa", "planning.enabled=false"]
    assert run_batch(load_scenario("exp3-corridor", dwa_alone)).results[0].success
    s = load_scenario("exp3-corridor", [*dwa_alone, "controller.safety.enabled=false"])
    e = run_batch(s, episodes=1).results[0]
    assert e.failure == "stalled"
    assert e.failure_position is not None and 2.0 < e.failure_position[0] < 4.0
    assert e.end_time < float(s.sim.t_max)


def test_unreachable_goal_ends_the_episode_with_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    box = [
        {"segment": {"from": [4.0, -2.0], "to": [8.0, -2.0]}},
        {"segment": {"from": [8.0, -2.0], "to": [8.0, 2.0]}},
        {"segment": {"from": [8.0, 2.0], "to": [4.0, 2.0]}},
        {"segment": {"from": [4.0, 2.0], "to": [4.0, -2.0]}},
    ]
    s = load_scenario(
        "exp1-square",
        ["controller.type=dwa", "planning.enabled=true", "goal.waypoints=[[6, 0]]", f"world.obstacles={box}"],
    )
    with caplog.at_level(logging.WARNING, logger="omniform.planning"):
        e = run_batch(s, episodes=1).results[0]
    assert e.failure == "unreachable"
    assert e.end_time < 1.0
    assert any("no collision-free path" in m for m in caplog.messages)
    # the reactive controller with planning: every episode unreachable, at its start, no traceback
    caplog.clear()
    s = load_scenario(
        "exp1-square", ["planning.enabled=true", "goal.waypoints=[[6, 0]]", f"world.obstacles={box}"]
    )
    with caplog.at_level(logging.WARNING, logger="omniform.planning"):
        batch = run_batch(s, episodes=3)
    assert [r.failure for r in batch.results] == ["unreachable"] * 3
    assert all(r.end_time == 0.0 and r.path_length == [0.0] * 4 for r in batch.results)
    assert batch.results[0].failure_position == pytest.approx([0.0, 0.0], abs=0.2)
    assert any("no collision-free path" in m for m in caplog.messages)


@pytest.mark.parametrize("name", ["u-trap", "maze"])
@pytest.mark.parametrize("controller", ["dwa", "reactive"])
def test_concave_worlds_need_planning(name: str, controller: str) -> None:
    """Planning on: the formation gets through; off: it stalls in front of the trap, reported with
    when and where."""
    for planning, expect in (("true", None), ("false", "stalled")):
        s = load_scenario(name, [f"controller.type={controller}", f"planning.enabled={planning}"])
        for e in run_batch(s, episodes=2).results:
            assert e.failure == expect, (planning, e.failure, e.failure_position)
            if expect == "stalled":
                assert e.failure_position is not None and e.end_time < float(s.sim.t_max)


def test_dwa_drives_every_corner_of_exp1() -> None:
    """exp1-square without the planner: the centroid must drive round the 2 m square, not cut across
    it. Before the waypoints were stops of the DWA reference (control/dwa/path.py), a heading target
    1.5 m ahead and the goal term's cost-to-go pulled it across every corner: in seeds 2–5 it came no
    closer than 0.4–1.2 m to two or three of the corners, 0.62–0.92 m off the square's sides, and
    was back at the start after 14–17 s, yet every episode counted as a success.

    Bound: 0.25 m from the polyline, the scorer's waypoint radius (max(2·tolerance, 0.25 m)); the
    fixed DWA measures 0.12–0.23 m (seeds 0–19), the largest at the corners, where it turns from
    the speed it braked to (measured in docs/experiments.md). It cannot be back sooner than the
    path length over its speed limit."""
    s = load_scenario("exp1-square", ["controller.type=dwa"])
    assert not planning_engaged(s)
    v_max = float(s.actuator.max_speed)
    for e in run_batch(s, episodes=4, seed=2, log_episodes=()).results:
        assert e.success, (e.failure, e.failure_position)
        assert e.waypoints_missed == 0
        assert e.max_path_deviation is not None and e.max_path_deviation < 0.25
        # start centroid (within a few cm of (0, 0)) → (0,0) → (2,0) → (2,2) → (0,2) → (0,0): ≥ 8 m
        assert e.time_to_goal is not None and e.time_to_goal >= 8.0 / v_max


@pytest.mark.parametrize("sets", [[], ["robots.start_noise_sd=4"], ["sensing.mode=lidar"]])
def test_a_planned_dwa_episode_does_not_depend_on_its_batch(sets: list[str]) -> None:
    """An episode's seed alone reproduces it (``Trajectory.seed``), with the DWA's planner too: its
    grid is laid around the scenario's nominal start (or the episode's own, when that lies outside:
    a start noise of 4 m puts some there), not around every start of the batch, which made an
    episode's plan, and so its run, depend on the episodes beside it."""
    s = load_scenario("u-trap", ["controller.type=dwa", "sim.t_max=4", *sets])
    batch = run_batch(s, episodes=4, seed=20, log_episodes=(2,))
    alone = run_batch(s, episodes=1, seed=22, log_episodes=(0,))
    a, b = batch.results[2], alone.results[0]
    assert (a.seed, b.seed) == (22, 22)
    assert {**vars(a), "episode": 0} == vars(b)
    np.testing.assert_array_equal(batch.trajectories[2].positions, alone.trajectories[0].positions)
    np.testing.assert_array_equal(batch.trajectories[2].planned_path, alone.trajectories[0].planned_path)


def test_dwa_in_lidar_mode_drives_through_the_doorway() -> None:
    """doorway with the lidar: the DWA's map of sensed points keeps the 2 m doorway open for its
    0.86 m footprint (the true map leaves 7 cm). On the map stamped cell by cell it was closed, and
    the team went around one of the wall's 6 m ends; three of six episodes (seeds 8800–8805) stalled
    on the detour, these two among them."""
    s = load_scenario("doorway", ["controller.type=dwa", "sensing.mode=lidar"])
    r = run_batch(s, episodes=2, seed=8802, log_episodes=(0, 1))
    for k, e in enumerate(r.results):
        assert e.success, (e.failure, e.failure_position)
        c = r.trajectories[k].positions.mean(axis=1)
        cross = c[np.argmax(c[:, 0] > 5.0)]
        assert -0.7 < cross[1] < 1.3  # through the doorway, not around the wall
