"""Built-in scenarios: they load, are listed, and hold the values the docs promise."""

from __future__ import annotations

import math
from itertools import combinations

import pytest

from omniform.config import list_builtin, load_scenario, scenario_hash, scenario_to_yaml
from omniform.config.loader import builtin_names, parse_yaml, scenario_from_dict

EXPECTED = ["hexagon-field", "moving-crossing", "thesis-numerical", "wall-gap"]


def test_list_builtin_sorted_with_descriptions() -> None:
    listed = list_builtin()
    names = [n for n, _ in listed]
    assert names == sorted(names)
    assert set(EXPECTED) <= set(names)
    for _, desc in listed:
        assert desc and "\n" not in desc


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_loads_and_round_trips(name: str) -> None:
    s = load_scenario(name)
    assert s.name == name
    assert s.description
    again = scenario_from_dict(parse_yaml(scenario_to_yaml(s)))
    assert again == s
    assert scenario_hash(again) == scenario_hash(s)


def test_thesis_numerical_values() -> None:
    s = load_scenario("thesis-numerical")
    assert s.robots.start == [(5, 10), (5, 12), (2, 10), (2, 12)]
    assert s.robots.radius == 0 and s.robots.start_noise_sd == 0
    assert s.formation.positions == [(0, 0), (0, 3), (-2, 0), (-2, 3)]
    assert s.formation.edge_list() == [(0, 1), (0, 2), (1, 3), (2, 3)]
    assert s.goal.final_goal == (-1, -1)
    assert [(o.kind, o.circle.center, o.circle.radius) for o in s.world.obstacles if o.circle] == [
        ("circle", (4, 7), 0.75),
        ("circle", (1, 4), 0.75),
    ]
    assert len(s.world.obstacles) == 2
    g = s.controller.gains
    assert (g.c_f, g.c_p, g.c_i, g.c_d, g.c_alpha, g.c_zeta) == (10, 1, 0.9, 0, 400, 10)
    assert s.controller.safe_distance == 0.5
    assert (s.sim.t_max, s.sim.dt) == (300, 0.01)


def test_hexagon_field_geometry() -> None:
    s = load_scenario("hexagon-field")
    assert s.n_robots == 6 and s.robots.radius == 0.15 and s.sim.t_max == 120
    for p in s.formation.positions:
        assert math.hypot(*p) == pytest.approx(1.5, abs=1e-5)
    assert len(s.formation.edge_list()) == 9
    circles = [o.circle for o in s.world.obstacles if o.circle is not None]
    assert len(circles) == 6
    assert all(0.3 <= c.radius <= 0.6 for c in circles)
    for a, b in combinations(circles, 2):
        assert math.dist(a.center, b.center) - a.radius - b.radius >= 2.5
    assert s.goal.final_goal == pytest.approx((14, 0))


def test_moving_crossing_has_a_moving_circle() -> None:
    s = load_scenario("moving-crossing")
    (obs,) = s.world.obstacles
    assert obs.kind == "circle" and obs.is_moving
    assert obs.motion is not None and obs.motion.velocity == (0, -0.4)
    assert s.goal.final_goal == (12, 0)


def test_wall_gap_is_centred_3m() -> None:
    s = load_scenario("wall-gap")
    ends = sorted(min(o.segment.from_[1], o.segment.to[1], key=abs) for o in s.world.obstacles if o.segment)
    assert ends == [-1.5, 1.5]
    assert all(o.segment.from_[0] == o.segment.to[0] == 6 for o in s.world.obstacles if o.segment)
