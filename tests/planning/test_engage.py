"""``planning.enabled: auto`` (the default): the planner engages where the straight line to the goal
is blocked for the formation footprint, and nowhere else (there the run is the one of ``false``, bit
for bit); bad values are refused by name."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict
from omniform.experiments.summary import summary_dict
from omniform.planning.engage import decide, planning_engaged
from omniform.planning.scenario import plan_reference
from omniform.simulation.engine import run_batch
from omniform.world.world import World

SHORT = ["sim.t_max=8", "controller.safety.enabled=false"]

#: a line of five robots 1 m apart (body 0.2 m): footprint 2 + 0.2 = 2.2 m
LINE: dict[str, Any] = {
    "robots": {"start_centroid": [0, 0], "radius": 0.2},
    "formation": {"shape": {"type": "line", "n": 5, "spacing": 1.0}, "graph": "knn(2)"},
    "goal": {"position": [12, 0]},
}


def _line_world(obstacles: list[dict[str, Any]], **planning: Any) -> Any:
    data = copy.deepcopy(LINE)
    data["world"] = {"obstacles": obstacles}
    if planning:
        data["planning"] = planning
    return scenario_from_dict(data)


def _seg(a: list[float], b: list[float]) -> dict[str, Any]:
    return {"segment": {"from": a, "to": b}}


def test_auto_is_the_default_and_true_false_keep_their_meaning() -> None:
    s = _line_world([_seg([6, -0.5], [6, 0.5])])
    assert s.planning.enabled == "auto"
    assert decide(s).engaged and decide(s).reason == "line blocked"
    on = _line_world([], enabled=True)
    off = _line_world([_seg([6, -0.5], [6, 0.5])], enabled=False)
    assert (decide(on).engaged, decide(on).reason) == (True, "enabled")
    assert (decide(off).engaged, decide(off).reason) == (False, "disabled")


@pytest.mark.parametrize(("gap", "engaged"), [(2.15, True), (2.25, False)])
def test_the_line_is_blocked_when_an_obstacle_is_nearer_than_the_footprint(gap: float, engaged: bool) -> None:
    # a circle of radius 0.3 whose surface is `gap` m from the straight line y = 0; footprint 2.2 m
    s = _line_world([{"circle": {"center": [6.0, gap + 0.3], "radius": 0.3}}])
    d = decide(s)
    assert d.footprint == pytest.approx(2.2)
    assert d.line_clearance == pytest.approx(gap, abs=1e-9)
    assert d.engaged is engaged
    assert d.reason == ("line blocked" if engaged else "line free")


def test_u_trap_and_maze_engage_and_open_worlds_do_not() -> None:
    for name, wall_x in (("u-trap", 7.0), ("maze", 4.0)):
        s = load_scenario(name)
        d = decide(s)
        # the straight line y = 0 crosses the U's back (x = 7) / the maze's first wall (x = 4)
        assert (d.engaged, d.reason, d.line_clearance) == (True, "line blocked", 0.0), (name, wall_x)
    # wall-gap: the 3 m gap's ends are 1.5 m from the line; footprint sqrt(0.5) + 0.15
    d = decide(load_scenario("wall-gap"))
    assert not d.engaged and d.line_clearance == pytest.approx(1.5)
    assert d.footprint == pytest.approx(math.sqrt(0.5) + 0.15)
    d = decide(load_scenario("exp1-square"))
    assert (d.engaged, d.reason, d.line_clearance) == (False, "line free", math.inf)


def test_the_path_keeps_out_of_the_avoidance_zone_where_there_is_room() -> None:
    # a 12 m wall across the line: the path around its end has room for footprint + safe_distance
    # (2.2 + 0.5 m: the planning grid reaches 3 m past the wall's end)
    wall = [_seg([6, -6], [6, 6])]
    d = decide(_line_world(wall))
    assert (d.engaged, d.margin) == (True, 0.5)
    # bounds 2.5 m past the wall's end: room for the footprint (2.2 + the grid's 0.07 m), not more
    tight = _line_world(wall, bounds=[[-3, -8.5], [15, 8.5]])
    d = decide(tight)
    assert (d.engaged, d.reason, d.margin) == (True, "line blocked", 0.0)


def test_a_doorway_is_taken_rather_than_a_long_detour() -> None:
    # doorway: a 2 m door (y = -0.7 .. 1.3 at x = 5); footprint 0.86 m fits (1.71 m + the grid's
    # 0.14 m), footprint + safe_distance (2.31 m) does not, and the way around the wall is long
    s = load_scenario("doorway")
    d = decide(s)
    assert (d.engaged, d.margin) == (True, 0.0)
    path = plan_reference(s, World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles]),
                          np.asarray(s.robots.start, dtype=float).mean(axis=0))  # fmt: skip
    assert path is not None
    # where the path crosses x = 5 it is inside the door
    k = int(np.argmax(path.points[:, 0] >= 5.0))
    a, b = path.points[k - 1], path.points[k]
    y = a[1] + (5.0 - a[0]) * (b[1] - a[1]) / (b[0] - a[0])
    assert -0.7 + d.footprint < y < 1.3 - d.footprint


def test_a_gap_only_a_deforming_formation_passes_runs_without_the_planner() -> None:
    box = [_seg([-3, -6], [15, -6]), _seg([15, -6], [15, 6]), _seg([15, 6], [-3, 6]), _seg([-3, 6], [-3, -6])]
    gate = [_seg([6, -6], [6, -1.25]), _seg([6, 1.25], [6, 6])]
    d = decide(_line_world(box + gate, squeeze=False))
    # 2.5 m gate: closed for the 4.4 m footprint disc, open for one 0.2 m body
    assert (d.engaged, d.reason) == (False, "deform")
    # ... and for the line turned along the way (planning.squeeze, the default)
    d = decide(_line_world(box + gate))
    assert (d.engaged, d.reason) == (True, "squeeze") and d.squeeze is not None
    closed = _line_world([*box, _seg([6, -6], [6, 6])])
    d = decide(closed)
    assert (d.engaged, d.reason) == (True, "unreachable")
    r = run_batch(closed, episodes=2, seed=0, log_episodes=())
    assert [x.failure for x in r.results] == ["unreachable", "unreachable"]
    assert r.planning["engaged"] and r.planning["enabled"] == "auto"


def _positions(name: str, overrides: list[str]) -> tuple[list[np.ndarray], dict[str, Any]]:
    s = load_scenario(name, overrides)
    r = run_batch(s, episodes=2, seed=3, log_episodes=(0, 1), engine="kernel")
    return [r.trajectories[e].positions for e in (0, 1)], summary_dict(r)["planning"]


def test_auto_runs_exactly_as_false_on_a_free_line_and_as_true_on_a_blocked_one() -> None:
    free, info = _positions("wall-gap", SHORT)
    assert info == {"enabled": "auto", "engaged": False, "reason": "line free", "line_clearance": 1.5,
                    "footprint": round(math.sqrt(0.5) + 0.15, 4), "margin": 0.0, "squeeze": None,
                    "takeover": 10.0, "takeovers": 0}  # fmt: skip
    off, info_off = _positions("wall-gap", [*SHORT, "planning.enabled=false"])
    assert info_off["reason"] == "disabled"
    for a, b in zip(free, off, strict=True):
        np.testing.assert_array_equal(a, b)
    auto, info = _positions("u-trap", SHORT)
    # planned with the avoidance radius (safe_distance 0.3 m) added: the U's arms leave room for it
    assert info["engaged"] and info["reason"] == "line blocked" and info["margin"] == 0.3
    on, _ = _positions("u-trap", [*SHORT, "planning.enabled=true", "planning.margin=0.3"])
    straight, _ = _positions("u-trap", [*SHORT, "planning.enabled=false"])
    for a, b, c in zip(auto, on, straight, strict=True):
        np.testing.assert_array_equal(a, b)
        assert np.abs(a - c).max() > 0.1  # the planned reference leaves the straight line


def test_planning_engaged_answers_as_decide() -> None:
    for name in ("u-trap", "wall-gap", "narrow-gate", "exp2-two-obstacles", "exp3-corridor"):
        s = load_scenario(name)
        assert planning_engaged(s) is decide(s).engaged
    # the thesis scenarios keep the reactive law alone; exp3 plans as shipped
    assert not planning_engaged(load_scenario("exp2-two-obstacles"))
    assert not planning_engaged(load_scenario("thesis-numerical"))
    assert planning_engaged(load_scenario("exp3-corridor"))
    assert planning_engaged(load_scenario("narrow-gate"))


@pytest.mark.parametrize("value", ["maybe", 1, "true", None, [True]])
def test_bad_values_are_refused_by_name(value: Any) -> None:
    data = copy.deepcopy(LINE)
    data["planning"] = {"enabled": value}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    (path, msg), *_ = err.value.problems
    assert path == "planning.enabled"
    assert msg.startswith("must be true, false or auto, not ")


def test_the_deform_warning_says_what_the_chosen_controller_does(caplog: pytest.LogCaptureFixture) -> None:
    # the reactive law deforms through; the DWA keeps the shape (grid-100 with the DWA: 10 of 10
    # trapped), and the warning said "the reactive controller runs" for both
    from omniform.config import load_scenario

    with caplog.at_level("WARNING", logger="omniform.planning"):
        assert decide(load_scenario("grid-100")).reason == "deform"
    assert "the reactive controller runs without the planner" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="omniform.planning"):
        assert decide(load_scenario("grid-100", ["controller.type=dwa"])).reason == "deform"
    assert "the DWA keeps the formation's shape and will not pass" in caplog.text
    assert "reactive controller runs" not in caplog.text
