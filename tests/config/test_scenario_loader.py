"""Loading files, overrides (--set), YAML errors, hashing and model helpers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from omniform.config import (
    ScenarioError,
    SegmentShape,
    load_scenario,
    scenario_from_dict,
    scenario_hash,
    scenario_to_yaml,
)


def write(tmp_path: Path, text: str, name: str = "scn.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_load_file_by_path_and_str(tmp_path: Path, minimal: dict[str, Any]) -> None:
    path = write(tmp_path, yaml.safe_dump(minimal), "my-case.yaml")
    s = load_scenario(path)
    assert s.name == "my-case"
    assert load_scenario(str(path)) == s


def test_explicit_name_wins(tmp_path: Path, minimal: dict[str, Any]) -> None:
    minimal["name"] = "explicit"
    assert load_scenario(write(tmp_path, yaml.safe_dump(minimal))).name == "explicit"


def test_overrides_valid() -> None:
    s = load_scenario(
        "thesis-numerical",
        ["controller.gains.c_f=8", "sim.episodes=5", "robots.start_noise_sd=1", "goal.position=[1,2]"],
    )
    assert s.controller.gains.c_f == 8
    assert s.sim.episodes == 5
    assert s.robots.start_noise_sd == 1
    assert s.goal.final_goal == (1, 2)


def test_override_creates_missing_sections(minimal: dict[str, Any]) -> None:
    s = scenario_from_dict(minimal, overrides=["controller.fixes.zeta_leak=0.5", "world.obstacles=[]"])
    assert s.controller.fixes.zeta_leak == 0.5


def test_override_list_item() -> None:
    s = load_scenario("thesis-numerical", ["world.obstacles[1].circle.radius=0.5", "robots.start[0]=[6, 10]"])
    assert s.world.obstacles[1].circle is not None and s.world.obstacles[1].circle.radius == 0.5
    assert s.robots.start[0] == (6, 10)


def test_override_does_not_mutate_input(minimal: dict[str, Any]) -> None:
    scenario_from_dict(minimal, overrides=["goal.position=[3, 3]"])
    assert minimal["goal"]["position"] == [10, 0]


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("controller.gains.cf=8", "controller.gains.cf: unknown key; did you mean 'c_f'?"),
        ("sim.episode=5", "sim.episode: unknown key; did you mean 'episodes'?"),
        ("controler.type=dwa", "controler: unknown key; did you mean 'controller'?"),
        ("sim.dt.x=1", "sim.dt.x: unknown key (sim.dt is not a mapping)"),
        (
            "world.obstacles[7].circle.radius=1",
            "world.obstacles[7]: index out of range (world.obstacles has 2 items)",
        ),
        ("sim.episodes", "--set: expected KEY=VALUE, got 'sim.episodes'"),
    ],
)
def test_override_bad_path(override: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("thesis-numerical", [override])
    assert str(info.value) == expected


@pytest.mark.parametrize(
    ("override", "start"),
    [
        ("sim.episodes=0", "sim.episodes: must be >= 1, got 0"),
        ("sim.dt=fast", "sim.dt: expected a number, got a string 'fast'"),
        ("goal.position=[1, 2", "goal.position: malformed value"),
        ("controller.gains.c_f=.nan", "controller.gains.c_f: must be a finite number"),
    ],
)
def test_override_bad_value(override: str, start: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("thesis-numerical", [override])
    assert str(info.value).startswith(start)


def test_malformed_yaml_gives_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, "name: x\nrobots:\n  start: [[1, 2], [3, 4]\ngoal: {position: [1, 1]}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: malformed YAML at line 4, column")
    assert "\n" not in msg


def test_bad_indentation_yaml(tmp_path: Path) -> None:
    path = write(tmp_path, "robots:\n  start: [[1, 2]]\n radius: 3\n")
    with pytest.raises(ScenarioError, match=r"line 3, column 2"):
        load_scenario(path)


def test_duplicate_yaml_key(tmp_path: Path) -> None:
    path = write(tmp_path, "name: a\nsim: {dt: 0.1}\nsim: {dt: 0.2}\n")
    with pytest.raises(ScenarioError, match=r"line 3, column 1: duplicate key 'sim'"):
        load_scenario(path)


def test_empty_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="empty"):
        load_scenario(write(tmp_path, "# nothing\n"))


def test_missing_file_names_builtins(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="hexagon-field"):
        load_scenario(tmp_path / "absent.yaml")


def test_hash_is_stable_and_sensitive() -> None:
    a = load_scenario("thesis-numerical")
    assert scenario_hash(a) == scenario_hash(load_scenario("thesis-numerical"))
    assert len(scenario_hash(a)) == 64
    b = load_scenario("thesis-numerical", ["sim.seed=1"])
    assert scenario_hash(a) != scenario_hash(b)


def test_yaml_dump_is_fully_resolved(tmp_path: Path, minimal: dict[str, Any]) -> None:
    s = scenario_from_dict(minimal)
    text = scenario_to_yaml(s)
    dumped = yaml.safe_load(text)
    assert dumped["controller"]["gains"]["c_alpha"] == 400.0
    assert dumped["actuator"]["max_speed"] == 0.7
    assert load_scenario(write(tmp_path, text)) == s


def test_formation_arrays(minimal: dict[str, Any]) -> None:
    minimal["formation"]["edges"] = [[0, 1], [1, 2]]
    minimal["formation"]["weights"] = [2, 3]
    f = scenario_from_dict(minimal).formation
    assert f.edge_array().tolist() == [[0, 1], [1, 2]]
    assert f.edge_array().dtype.kind == "i"
    assert f.weight_array().tolist() == [2.0, 3.0]
    np.testing.assert_allclose(f.laplacian(), [[2, -2, 0], [-2, 5, -3], [0, -3, 3]])


def test_complete_graph_default(minimal: dict[str, Any]) -> None:
    f = scenario_from_dict(minimal).formation
    assert f.edge_array().tolist() == [[0, 1], [0, 2], [1, 2]]
    np.testing.assert_allclose(f.weight_array(), [1, 1, 1])
    np.testing.assert_allclose(f.laplacian().sum(axis=1), 0)


def test_waypoint_goal(minimal: dict[str, Any]) -> None:
    minimal["goal"] = {"waypoints": [[1, 1], [2, 2]], "speed": 0.5}
    g = scenario_from_dict(minimal).goal
    assert g.final_goal == (2, 2) and g.speed == 0.5


def test_segment_alias() -> None:
    seg = SegmentShape.between((0, 0), (1, 0))
    assert seg.from_ == (0, 0)
    assert seg.model_dump(mode="json") == {"from": [0.0, 0.0], "to": [1.0, 0.0]}


def test_models_are_frozen(minimal: dict[str, Any]) -> None:
    s = scenario_from_dict(minimal)
    with pytest.raises(ValueError):
        s.sim.dt = 1.0


def test_non_string_key_in_yaml(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "robots: {start: [[0, 0], [1, 0]]}\nformation: {positions: [[0, 0], [1, 0]]}\n"
        "goal: {position: [5, 5]}\nsim: {1: 2}\n",
    )
    with pytest.raises(ScenarioError, match=r"^sim\.1: unknown key; keys must be strings$"):
        load_scenario(path)


def test_override_index_out_of_range_inside_point() -> None:
    with pytest.raises(ScenarioError, match=r"robots\.start\[0\]\[2\]: index out of range"):
        load_scenario("thesis-numerical", ["robots.start[0][2]=3"])
    assert load_scenario("thesis-numerical", ["robots.start[0][1]=3"]).robots.start[0] == (5, 3)
