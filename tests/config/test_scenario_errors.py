"""Invalid scenarios give a ScenarioError with one path-named line per problem."""

from __future__ import annotations

import math
from typing import Any

import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict


def error_of(data: Any) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    return str(info.value)


def test_minimal_defaults(minimal: dict[str, Any]) -> None:
    s = scenario_from_dict(minimal, name_hint="tiny")
    assert s.name == "tiny" and s.n_robots == 3
    assert s.controller.gains.c_alpha == 400 and s.sim.dt == 0.01 and s.world.obstacles == []
    assert s.formation.edges is None and len(s.formation.edge_list()) == 3


def test_unknown_key_names_path_and_suggestion(minimal: dict[str, Any]) -> None:
    minimal["sim"] = {"episode": 3}
    assert error_of(minimal) == "sim.episode: unknown key; did you mean 'episodes'?"


def test_unknown_top_level_key(minimal: dict[str, Any]) -> None:
    minimal["controler"] = {}
    assert error_of(minimal) == "controler: unknown key; did you mean 'controller'?"


def test_unknown_key_without_close_match_lists_keys(minimal: dict[str, Any]) -> None:
    minimal["sensing"] = {"zzz": 1}
    assert error_of(minimal) == "sensing.zzz: unknown key; valid keys are 'mode', 'lidar', 'perception'"


def test_typo_inside_list_item(minimal: dict[str, Any]) -> None:
    minimal["world"] = {
        "obstacles": [{"circle": {"center": [5, 5], "radius": 1}}, {"circle": {"centre": [1, 2]}}]
    }
    msg = error_of(minimal)
    assert "world.obstacles[1].circle.centre: unknown key; did you mean 'center'?" in msg.splitlines()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize(
    ("where", "path"),
    [
        (("sim", "dt"), "sim.dt"),
        (("controller", "gains", "c_f"), "controller.gains.c_f"),
        (("goal", "position", 1), "goal.position[1]"),
        (("formation", "weights"), "formation.weights"),
    ],
)
def test_non_finite_numbers_rejected(
    minimal: dict[str, Any], bad: float, where: tuple[Any, ...], path: str
) -> None:
    node: Any = minimal
    for key in where[:-1]:
        node = node.setdefault(key, {})
    node[where[-1]] = bad
    (line,) = error_of(minimal).splitlines()
    assert line.startswith(f"{path}: ")
    assert "finite" in line


def test_wrong_type_message(minimal: dict[str, Any]) -> None:
    minimal["sim"] = {"dt": "fast", "episodes": 2.5, "seed": True}
    lines = error_of(minimal).splitlines()
    assert "sim.dt: expected a number, got a string 'fast'" in lines
    assert "sim.episodes: expected an integer, got a number 2.5" in lines
    assert "sim.seed: expected an integer, got a boolean True" in lines


def test_section_must_be_mapping(minimal: dict[str, Any]) -> None:
    minimal["controller"] = [1, 2]
    assert error_of(minimal) == "controller: expected a mapping, got a list [1, 2]"


def test_bad_point(minimal: dict[str, Any]) -> None:
    minimal["goal"] = {"position": [1, 2, 3]}
    assert error_of(minimal) == "goal.position: expected a point [x, y] of 2 numbers, got 3 items"


def test_missing_required(minimal: dict[str, Any]) -> None:
    del minimal["goal"]
    assert error_of(minimal) == "goal: required field is missing"


def test_goal_needs_exactly_one_kind(minimal: dict[str, Any]) -> None:
    minimal["goal"] = {"position": [1, 1], "waypoints": [[2, 2]]}
    assert error_of(minimal) == "goal: give exactly one of 'position' or 'waypoints'"


def test_literal_choice(minimal: dict[str, Any]) -> None:
    minimal["controller"] = {"type": "mpc"}
    msg = error_of(minimal)
    assert msg.startswith("controller.type: unknown controller 'mpc'; registered: dwa, reactive")


def test_too_few_robots() -> None:
    data = {"robots": {"start": [[0, 0]]}, "formation": {"positions": [[0, 0]]}, "goal": {"position": [1, 1]}}
    msg = error_of(data)
    assert "robots.start: needs at least 2 items, got 1" in msg


def test_disconnected_graph_lists_components() -> None:
    pts = [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]]
    data = {
        "robots": {"start": pts},
        "formation": {"positions": pts, "edges": [[0, 1], [2, 3], [3, 4]]},
        "goal": {"position": [9, 9]},
    }
    assert error_of(data) == "formation.edges: graph is not connected: components {0, 1} and {2, 3, 4}"


def test_edge_to_missing_robot(minimal: dict[str, Any]) -> None:
    minimal["formation"]["edges"] = [[0, 1], [1, 2], [2, 5]]
    assert error_of(minimal) == "formation.edges[2]: robot 5 does not exist (robots are 0..2)"


def test_duplicate_and_self_edges(minimal: dict[str, Any]) -> None:
    minimal["formation"]["edges"] = [[0, 1], [1, 2], [2, 2], [1, 0]]
    lines = error_of(minimal).splitlines()
    assert lines == [
        "formation.edges[2]: self edge [2, 2]",
        "formation.edges[3]: duplicate of edges[0] [1, 0]",
    ]


def test_bad_edge_shape(minimal: dict[str, Any]) -> None:
    minimal["formation"]["edges"] = [[0, 1, 2]]
    assert error_of(minimal).startswith("formation.edges[0]: expected an edge [i, j]")


@pytest.mark.parametrize(
    ("weights", "path"), [(-1, "formation.weights"), ([1, 0, 2], "formation.weights[1]")]
)
def test_non_positive_weights(minimal: dict[str, Any], weights: Any, path: str) -> None:
    minimal["formation"]["weights"] = weights
    (line,) = error_of(minimal).splitlines()
    assert line.startswith(f"{path}: must be a finite number > 0")


def test_weights_length(minimal: dict[str, Any]) -> None:
    minimal["formation"]["weights"] = [1, 2]
    assert error_of(minimal) == "formation.weights: has 2 weights but there are 3 edges"


def test_mismatched_lengths_reported_first(minimal: dict[str, Any]) -> None:
    minimal["formation"]["positions"].append([5, 5])
    minimal["formation"]["edges"] = [[0, 3], [0, 1], [1, 2]]
    lines = error_of(minimal).splitlines()
    assert lines[0] == "formation.positions: has 4 positions but robots.start has 3 robots (one per robot)"


def test_identical_desired_positions(minimal: dict[str, Any]) -> None:
    minimal["formation"]["positions"][2] = [0, 0]
    assert error_of(minimal) == "formation.positions[2]: same desired position as positions[0] (0, 0)"


def test_impossible_formation_for_body_radius(minimal: dict[str, Any]) -> None:
    minimal["robots"]["radius"] = 0.6
    minimal["robots"]["start"] = [[0, 0], [5, 0], [0, 5]]
    lines = error_of(minimal).splitlines()
    assert lines[0].startswith(
        "formation.positions[1]: impossible formation: desired positions of robots 0 and 1"
    )


def test_overlapping_starts(minimal: dict[str, Any]) -> None:
    minimal["robots"]["radius"] = 0.3
    minimal["robots"]["start"] = [[0, 0], [0.5, 0], [3, 3]]
    minimal["formation"]["positions"] = [[0, 0], [1, 0], [0, 1]]
    assert error_of(minimal).startswith("robots.start[1]: robots 0 and 1 start 0.5 m apart")


@pytest.mark.parametrize(
    "obstacle",
    [
        {"circle": {"center": [0, 0.9], "radius": 0.2}},
        {"polygon": [[0.5, -0.2], [1.5, -0.2], [1.5, 0.2], [0.5, 0.2]]},
        {"segment": {"from": [-1, 1], "to": [1, 1]}},
    ],
)
def test_start_inside_obstacle(minimal: dict[str, Any], obstacle: dict[str, Any]) -> None:
    minimal["world"] = {"obstacles": [obstacle]}
    msg = error_of(minimal)
    assert "world.obstacles[0]" in msg and msg.startswith("robots.start[")


def test_start_inside_obstacle_allowed_with_noise(minimal: dict[str, Any]) -> None:
    minimal["world"] = {"obstacles": [{"circle": {"center": [0, 0.9], "radius": 0.2}}]}
    minimal["robots"]["start_noise_sd"] = 1.0
    assert scenario_from_dict(minimal).robots.start_noise_sd == 1.0


@pytest.mark.parametrize(
    ("obstacle", "expected"),
    [
        ({}, "world.obstacles[0]: give exactly one shape key of 'circle', 'polygon', 'segment' (got none)"),
        (
            {"circle": {"center": [9, 9], "radius": 1}, "segment": {"from": [20, 0], "to": [20, 1]}},
            "world.obstacles[0]: give exactly one shape key of 'circle', 'polygon', 'segment' "
            "(got circle, segment)",
        ),
        (
            {"polygon": [[5, 5], [6, 5]]},
            "world.obstacles[0].polygon: a polygon needs at least 3 vertices, got 2",
        ),
        (
            {"polygon": [[5, 5], [6, 5], [5, 6], [6, 6]]},
            "world.obstacles[0].polygon: polygon is not convex (at vertex 2)",
        ),
        (
            {"polygon": [[5, 5], [6, 5], [7, 5]]},
            "world.obstacles[0].polygon: polygon folds back on itself at vertex 0",
        ),
        (
            {"segment": {"from": [5, 5], "to": [5, 5]}},
            "world.obstacles[0].segment.to: segment end points are identical (5, 5)",
        ),
        ({"circle": {"center": [5, 5], "radius": 0}}, "world.obstacles[0].circle.radius: must be > 0, got 0"),
        (
            {"circle": {"center": [5, 5], "radius": 1}, "motion": {"waypoints": [[6, 6]]}},
            "world.obstacles[0].motion.speed: required with 'waypoints' (m/s, > 0)",
        ),
        (
            {"circle": {"center": [5, 5], "radius": 1}, "motion": {}},
            "world.obstacles[0].motion: give exactly one of 'velocity' or 'waypoints'",
        ),
    ],
)
def test_obstacle_errors(minimal: dict[str, Any], obstacle: dict[str, Any], expected: str) -> None:
    minimal["world"] = {"obstacles": [obstacle]}
    assert error_of(minimal) == expected


def test_pentagram_is_not_convex(minimal: dict[str, Any]) -> None:
    star = [[10 + math.cos(2 * math.pi * 2 * k / 5), math.sin(2 * math.pi * 2 * k / 5)] for k in range(5)]
    minimal["world"] = {"obstacles": [{"polygon": star}]}
    assert "self-intersecting" in error_of(minimal)


def test_clockwise_polygon_accepted_and_stored_as_given(minimal: dict[str, Any]) -> None:
    cw = [[5, 5], [5, 6], [6, 6], [6, 5]]
    minimal["world"] = {"obstacles": [{"polygon": cw}]}
    s = scenario_from_dict(minimal)
    assert s.world.obstacles[0].polygon == [tuple(p) for p in cw]
    assert s.world.obstacles[0].kind == "polygon"


def test_actuator_order(minimal: dict[str, Any]) -> None:
    minimal["actuator"] = {"min_speed": 0.9}
    assert error_of(minimal) == "actuator.min_speed: must be <= max_speed (0.9 > 0.7)"


def test_no_acceleration_limit_and_the_dwa(minimal: dict[str, Any]) -> None:
    # null = no limit over time: fine for the reactive law, refused for the DWA unless it has its own
    minimal["actuator"] = {"max_accel": None}
    assert scenario_from_dict(minimal).actuator.accel_limit == math.inf
    minimal["controller"] = {"type": "dwa"}
    assert error_of(minimal) == (
        "controller.dwa.max_accel: the DWA needs an acceleration limit (m/s^2) and actuator.max_accel "
        "is null (no limit): give controller.dwa.max_accel"
    )
    minimal["controller"] = {"type": "dwa", "dwa": {"max_accel": 2.0}}
    assert scenario_from_dict(minimal).controller.dwa.max_accel == 2.0


def test_t_max_at_least_dt(minimal: dict[str, Any]) -> None:
    minimal["sim"] = {"dt": 0.5, "t_max": 0.1}
    assert error_of(minimal) == "sim.t_max: must be >= dt (0.1 < 0.5)"


def test_several_problems_one_line_each(minimal: dict[str, Any]) -> None:
    minimal["sim"] = {"dt": -1, "episods": 2}
    minimal["controller"] = {"gains": {"c_f": -2}}
    lines = error_of(minimal).splitlines()
    assert sorted(line.split(":")[0] for line in lines) == ["controller.gains.c_f", "sim.dt", "sim.episods"]


def test_top_level_not_mapping() -> None:
    assert error_of([1, 2]).startswith("scenario: expected a mapping")
    assert error_of(None) == "scenario: the scenario is empty"


def test_unknown_source_names_builtins() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("thesis")
    assert "thesis-numerical" in str(info.value) and "wall-gap" in str(info.value)
