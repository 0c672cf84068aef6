"""The default robot–robot avoidance distance (control.params.robot_safe_distance): by hand, and
what it changes for a user's tight formation (the push must not act in the formation itself)."""

from __future__ import annotations

import pytest

from omniform.config import load_scenario, scenario_from_dict
from omniform.config.checks import scenario_warnings
from omniform.control.gains import gains_used
from omniform.control.params import ROBOT_SAFE, build_params, formation_body_gap, robot_safe_distance
from omniform.simulation.engine import run_batch

SQUARE = [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]


def _square(radius: float = 0.29, **controller: float) -> dict:
    """The thesis' 0.8 m Nexus square to a goal 8 m away between two posts, every other default."""
    return {
        "robots": {"start": SQUARE, "radius": radius, "start_noise_sd": 0.05},
        "formation": {"positions": SQUARE, "edges": [[0, 1], [1, 2], [2, 3], [3, 0]]},
        "goal": {"position": [8.0, 0.0]},
        "world": {"obstacles": [{"circle": {"center": [4.0, 1.6], "radius": 0.5}},
                                {"circle": {"center": [4.0, -1.6], "radius": 0.5}}]},
        "controller": dict(controller),
        "sim": {"t_max": 70},
    }


def test_default_is_nine_tenths_of_the_least_body_gap_capped_at_30_cm() -> None:
    s = scenario_from_dict(_square())
    # by hand: side 0.8 m, bodies 2 × 0.29 m: gap 0.22 m, 0.9 × 0.22 = 0.198 m
    assert formation_body_gap(s) == pytest.approx(0.22, abs=1e-12)
    assert robot_safe_distance(s) == pytest.approx(0.198, abs=1e-12)
    assert build_params(s)[ROBOT_SAFE] == pytest.approx(0.198, abs=1e-12)
    assert gains_used(s)["robot_safe_distance"] == pytest.approx(0.198, abs=1e-6)
    # small bodies: gap 0.8 − 0.1 = 0.7 m, the cap 0.3 m
    assert robot_safe_distance(scenario_from_dict(_square(radius=0.05))) == 0.3
    # a given value wins
    assert robot_safe_distance(scenario_from_dict(_square(robot_safe_distance=0.25))) == 0.25
    # the built-ins that set it keep it; thesis-numerical (gap 2 m) keeps 0.3
    assert robot_safe_distance(load_scenario("exp2-two-obstacles")) == 0.2
    assert robot_safe_distance(load_scenario("thesis-numerical")) == 0.3


def test_a_given_distance_the_formation_breaks_is_warned_about() -> None:
    warned = scenario_warnings(scenario_from_dict(_square(robot_safe_distance=0.3)))
    assert [k for k, _ in warned] == ["controller.robot_safe_distance"]
    assert "0.22 m" in warned[0][1]
    assert scenario_warnings(scenario_from_dict(_square())) == []
    assert scenario_warnings(scenario_from_dict(_square(robot_safe_distance=0.2))) == []


def test_a_tight_square_reaches_the_goal_with_the_default_and_not_with_the_old_fixed_one() -> None:
    ok = run_batch(scenario_from_dict(_square()), episodes=2, seed=4, log_episodes=()).results
    assert all(r.success for r in ok), [r.failure for r in ok]
    # the former default 0.3 m pushes the robots apart inside their own formation: a limit cycle
    old = run_batch(scenario_from_dict(_square(robot_safe_distance=0.3)), episodes=2, seed=4,
                    log_episodes=()).results
    assert not any(r.success for r in old)
