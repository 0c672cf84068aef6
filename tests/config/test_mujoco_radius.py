"""MuJoCo's chassis as the controllers' body disc when a scenario gives no robots.radius, by hand."""

from __future__ import annotations

import math

import pytest

from omniform.config import ScenarioError, scenario_from_dict
from omniform.config.checks import scenario_warnings

CHASSIS = 0.5 * math.hypot(0.425, 0.375)  # the Nexus body_size's circumradius, 0.2834 m


def _circle(**robots: float) -> dict:
    return {
        "robots": {"start_centroid": [0.0, 0.0], **robots},
        "formation": {"shape": {"type": "circle", "n": 6, "spacing": 1.0}},
        "goal": {"position": [5.0, 0.0]},
        "backend": "mujoco",
    }


def test_no_radius_in_mujoco_is_the_chassis_circumradius() -> None:
    s = scenario_from_dict(_circle())
    assert s.robots.radius == pytest.approx(CHASSIS, abs=1e-6)
    assert scenario_warnings(s) == []
    # another chassis: its own circumradius
    other = {**_circle(), "mujoco": {"body_size": [0.3, 0.4, 0.1]}}
    assert scenario_from_dict(other).robots.radius == pytest.approx(0.25, abs=1e-6)
    # the 2D engine keeps point robots
    flat = {k: v for k, v in _circle().items() if k != "backend"}
    assert scenario_from_dict(flat).robots.radius == 0.0


def test_a_given_radius_wins_with_a_warning_when_smaller_than_the_chassis() -> None:
    s = scenario_from_dict(_circle(radius=0.15))
    assert s.robots.radius == 0.15
    (warning,) = scenario_warnings(s)
    assert warning[0] == "robots.radius" and "0.283 m" in warning[1]
    assert scenario_warnings(scenario_from_dict(_circle(radius=0.29))) == []


def test_starts_too_close_for_the_chassis_are_refused() -> None:
    # 0.5 m apart: fine for point robots, overlapping Nexus bodies (2 × 0.283 m)
    tight = {**_circle(), "formation": {"shape": {"type": "circle", "n": 6, "spacing": 0.5}}}
    with pytest.raises(ScenarioError, match=r"robots\.radius"):
        scenario_from_dict(tight)
