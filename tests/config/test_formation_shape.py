"""Scenario keys formation.shape / formation.graph / formation.rigid and robots.start_centroid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict, scenario_to_yaml


def _grid(**formation: Any) -> dict[str, Any]:
    f: dict[str, Any] = {"shape": {"type": "grid", "n": 9, "spacing": 1.0}, "graph": "delaunay"}
    f.update(formation)
    return {
        "robots": {"start_centroid": [-4.0, 2.0], "radius": 0.15},
        "formation": f,
        "goal": {"position": [10.0, 2.0]},
    }


def test_a_shape_and_a_rule_become_positions_edges_and_starts() -> None:
    s = scenario_from_dict(_grid())
    p = s.formation.position_array()
    # 3 × 3 robots 1 m apart, row by row, centred
    want = np.array([[c, -r] for r in range(3) for c in range(3)], dtype=float)
    np.testing.assert_allclose(p, want - want.mean(axis=0), atol=1e-12)
    # a triangulated square grid: 12 sides + 4 diagonals
    assert len(s.formation.edge_list()) == 16
    # the robots start in formation, centred at start_centroid
    start = np.asarray(s.robots.start)
    np.testing.assert_allclose(start - start.mean(axis=0), p, atol=1e-12)
    np.testing.assert_allclose(start.mean(axis=0), [-4.0, 2.0], atol=1e-12)


def test_a_written_back_scenario_loads_again_unchanged(tmp_path: Path) -> None:
    s = scenario_from_dict(_grid(graph="rigid", rigid=True))
    path = tmp_path / "again.yaml"
    path.write_text(scenario_to_yaml(s), encoding="utf-8")
    assert load_scenario(path) == s


@pytest.mark.parametrize(
    ("change", "where", "text"),
    [
        ({"graph": "ring", "rigid": True}, "formation.edges", "not rigid at the desired positions"),
        ({"graph": "knn(9)"}, "formation.graph", "knn(9) needs more than 9 robots"),
        ({"graph": "star"}, "formation.graph", "unknown graph rule 'star'"),
        ({"shape": {"type": "line", "n": 4, "spacing": 1.0}}, "formation.graph", "not all on one line"),
        ({"shape": {"type": "grid", "n": 1, "spacing": 1.0}}, "formation.shape.n", "or equal to 2"),
        ({"shape": {"type": "grid", "n": 4, "spacing": 0.0}}, "formation.shape.spacing", "greater than 0"),
        ({"shape": {"type": "hex", "n": 4, "spacing": 1.0}}, "formation.shape.type", "'grid'"),
        ({"positions": [[0, 0], [1, 0]]}, "formation.positions", "not the shape's positions"),
    ],
)
def test_impossible_shapes_and_rules_name_the_key(change: dict[str, Any], where: str, text: str) -> None:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_grid(**change))
    assert any(p == where and text in m for p, m in err.value.problems), err.value.problems


def test_a_shaped_formation_keeps_the_explicit_checks() -> None:
    # 0.2 m apart is closer than two bodies of radius 0.15: the same error as listed positions
    with pytest.raises(ScenarioError, match="formation"):
        scenario_from_dict(_grid(shape={"type": "circle", "n": 6, "spacing": 0.2}))


def test_start_and_start_centroid_must_agree() -> None:
    d = _grid()
    d["robots"]["start"] = [[0.0, 0.0]] * 9
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(d)
    assert any(p == "robots.start" and "give one" in m for p, m in err.value.problems)


def test_grid_100_is_a_triangulated_10_by_10_grid() -> None:
    s = load_scenario("grid-100")
    assert s.n_robots == 100
    # 10 × 10 grid: 90 horizontal + 90 vertical links + one diagonal in each of the 81 cells
    assert len(s.formation.edge_list()) == 90 + 90 + 81
    p = s.formation.position_array()
    assert np.ptp(p[:, 0]) == pytest.approx(9.0) and np.ptp(p[:, 1]) == pytest.approx(9.0)
    np.testing.assert_allclose(np.mean(s.robots.start, axis=0), [0.0, 0.0], atol=1e-12)
