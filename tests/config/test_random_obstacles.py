"""``world.random_obstacles``: a seeded circle field that respects its gaps and reloads identically."""

from __future__ import annotations

import copy
import math
from itertools import combinations
from typing import Any

import pytest
import yaml

from omniform.config import ScenarioError, load_scenario, scenario_hash, scenario_to_yaml
from omniform.config.loader import parse_yaml, scenario_from_dict

FIELD: dict[str, Any] = {
    "robots": {"start": [[0, -0.5], [0, 0.5]], "radius": 0.2},
    "formation": {"positions": [[0, 0], [0, 1]]},
    "goal": {"waypoints": [[0, 0], [12, 0]]},
    "world": {
        "obstacles": [
            {"circle": {"center": [6, 0], "radius": 1.0}},
            {"segment": {"from": [3, -3], "to": [3, -1]}},
        ],
        "random_obstacles": {
            "count": 15,
            "radius": [0.2, 0.5],
            "area": [[1, -4], [11, 4]],
            "seed": 3,
            "min_gap": 0.8,
            "clear_of_start_and_goal": 1.0,
        },
    },
}


def _field(**changes: Any) -> dict[str, Any]:
    data = copy.deepcopy(FIELD)
    data["world"]["random_obstacles"].update(changes)
    return data


def _generated(data: dict[str, Any]) -> list[tuple[tuple[float, float], float]]:
    s = scenario_from_dict(data)
    obs = s.world.obstacles
    assert s.world.generated_count == len(obs) - 2
    return [(o.circle.center, o.circle.radius) for o in obs[2:] if o.circle is not None]


def test_every_circle_respects_area_radius_gaps_and_clearances() -> None:
    circles = _generated(_field())
    assert len(circles) == 15
    for (x, y), r in circles:
        assert 1 <= x <= 11 and -4 <= y <= 4 and 0.2 <= r <= 0.5
        # start bodies (radius 0.2) and every waypoint stay 1 m clear
        for p, pr in [((0, -0.5), 0.2), ((0, 0.5), 0.2), ((0, 0), 0.0), ((12, 0), 0.0)]:
            assert math.dist((x, y), p) - r - pr >= 1.0 - 1e-12
        # 0.8 m from the explicit circle and the explicit wall (closest point by hand: x = 3, y in [-3, -1])
        assert math.dist((x, y), (6, 0)) - r - 1.0 >= 0.8 - 1e-12
        wall = math.hypot(x - 3, y - min(max(y, -3), -1))
        assert wall - r >= 0.8 - 1e-12
    for (a, ra), (b, rb) in combinations(circles, 2):
        assert math.dist(a, b) - ra - rb >= 0.8 - 1e-12


def test_same_seed_same_field_other_seed_other_field() -> None:
    assert _generated(_field()) == _generated(_field())
    assert _generated(_field()) != _generated(_field(seed=4))


def test_dump_keeps_the_key_not_the_circles_and_reloads_equal() -> None:
    s = scenario_from_dict(_field())
    text = scenario_to_yaml(s)
    dumped = yaml.safe_load(text)
    assert len(dumped["world"]["obstacles"]) == 2
    assert dumped["world"]["random_obstacles"]["count"] == 15
    again = scenario_from_dict(parse_yaml(text))
    assert again == s and scenario_hash(again) == scenario_hash(s)
    assert len(again.world.obstacles) == 17


def test_one_radius_number_is_a_fixed_radius() -> None:
    assert {r for _, r in _generated(_field(radius=0.3))} == {0.3}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"count": 60}, "world.random_obstacles: only "),
        # 500 circles 0.8 m apart cannot fit in the area whatever the draws: refused before drawing
        ({"count": 500}, "need at least 565.5 m^2 but the area offers 103 m^2"),
        ({"radius": [0.5, 0.2]}, "min <= max"),
        ({"radius": -1}, "must be > 0"),
        ({"area": [[5, 0], [1, 4]]}, "x_max > x_min"),
        ({"count": 0}, "count"),
        ({"sead": 1}, "did you mean 'seed'"),
    ],
)
def test_bad_fields_name_the_problem(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_field(**changes))
    assert message in str(err.value)
    assert "world.random_obstacles" in str(err.value)


def test_builtin_dense_can_be_reseeded_from_the_command_line() -> None:
    a = load_scenario("dense")
    b = load_scenario("dense", ["world.random_obstacles.seed=8"])
    assert a.world.generated_count == b.world.generated_count == 14
    assert [o.circle for o in a.world.obstacles] != [o.circle for o in b.world.obstacles]
