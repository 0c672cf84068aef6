"""The filter as the laws call it: counters, run-summary keys, the agents' fixed-width tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control.safety import guard as G  # noqa: N812
from omniform.control.safety.params import ENABLED, build_safety_params, safety_enabled


def test_variants_choose_the_filter() -> None:
    assert safety_enabled(load_scenario("exp1-square").controller)
    assert not safety_enabled(load_scenario("exp1-square", ["controller.variant=thesis"]).controller)
    off = load_scenario("exp1-square", ["controller.safety.enabled=false"])
    assert build_safety_params(off)[ENABLED] == 0.0
    on = load_scenario("exp1-square", ["controller.variant=thesis", "controller.safety.enabled=true"])
    assert build_safety_params(on)[ENABLED] == 1.0


def test_summary_counts_robot_steps() -> None:
    st = np.zeros((2, G.STAT_SIZE))
    st[:, G.CALLS] = [100, 100]
    st[:, G.LIMITED_N] = [10, 0]
    st[:, G.FILTERED_N] = [5, 20]
    st[:, G.BRAKING_N] = [1, 0]
    st[:, G.H_MIN] = [0.3, -0.01]
    out = G.summary(st)
    assert out["safety_activity"] == pytest.approx(26 / 200)
    assert out["safety_limited"] == pytest.approx(10 / 200)
    assert out["safety_braking"] == 1
    assert out["min_barrier"] == pytest.approx(-0.01)
    st[:, G.H_MIN] = math.inf
    assert G.summary(st)["min_barrier"] is None
    assert G.summary(np.zeros((3, G.STAT_SIZE))) == {}


def test_batch_summaries_are_each_episodes_own() -> None:
    """A batch's summaries: {} for the episodes the filter never ran in, else the episode's own."""
    st = np.zeros((3, 2, G.STAT_SIZE))
    st[0, :, G.CALLS] = [50, 50]
    st[0, :, G.FILTERED_N] = [5, 0]
    st[0, :, G.H_MIN] = [0.2, 0.1]
    st[2, 1, G.CALLS] = 7
    st[2, 1, G.H_MIN] = -0.03
    out = G.summaries(st)
    assert out[1] == {}
    assert out[0]["safety_activity"] == pytest.approx(5 / 100) and out[0]["min_barrier"] == pytest.approx(0.1)
    assert out[2]["min_barrier"] == pytest.approx(-0.03) and out[2]["safety_activity"] == 0.0
    assert out == [G.summary(x) for x in st]


def test_guard_off_returns_the_nominal_command_and_touches_nothing() -> None:
    prm = build_safety_params(load_scenario("exp1-square", ["controller.safety.enabled=false"]))
    rv, known, state, nxt, rows, poly, stats = G.new_tables(2, 3, 1, prm)
    before = nxt.copy()
    safety = (np.zeros((2, 2)), rv, known, state, nxt, rows, poly, prm, stats, np.zeros((2, 3), dtype=bool),
              G.NO_INDEX)
    away = np.zeros((2, 3, 2))
    away[0, 0] = (0.21, 0.0)  # touching: the filter would act
    u = G.guard(0, -5.0, 0.0, np.zeros((2, 2)), away, np.array([1, 0]), np.zeros((2, 1, 2)),
                np.zeros(2, dtype=np.int64), safety, G.no_edges(2))
    assert u == (-5.0, 0.0)
    assert np.array_equal(nxt, before)
    assert stats[0, G.CALLS] == 0.0


def test_guard_on_stops_a_robot_driving_into_a_wall_and_counts_it() -> None:
    prm = build_safety_params(load_scenario("exp1-square"))
    rv, known, state, nxt, rows, poly, stats = G.new_tables(1, 1, 1, prm)
    away = np.array([[[0.2 + 0.05, 0.0]]])  # wall point 5 cm beyond the body, at -x
    safety = (np.zeros((1, 2)), rv, known, state, nxt, rows, poly, prm, stats, np.zeros((1, 1), dtype=bool),
              G.NO_INDEX)
    ux, _ = G.guard(0, -0.7, 0.0, np.zeros((1, 2)), away, np.array([1]), np.zeros((1, 1, 2)),
                    np.zeros(1, dtype=np.int64), safety, G.no_edges(1))
    # 1.2 mm inside the margin (+ profile allowance): the command leads out, never toward the wall
    # (a command through the profile's deadzone, so it is larger than the velocity it drives)
    assert ux > 0.0
    assert stats[0, G.CALLS] == 1.0 and stats[0, G.FILTERED_N] + stats[0, G.BRAKING_N] == 1.0
    assert stats[0, G.H_MIN] < 0.2


def test_agent_tables_keep_the_nearest_rows_in_order() -> None:
    prm = build_safety_params(load_scenario("exp1-square"))
    t = G.RobotTables(prm, 3)
    far = np.array([[5.0, 0.0]] * (G.AGENT_POINTS + 5))
    far[3] = (0.5, 0.0)
    far[-1] = (0.4, 0.0)
    away, n_away, robots, n_robots, safety = t.tables(far, np.array([[1.0, 0.0]]), None)
    assert away.shape == (1, G.AGENT_POINTS, 2) and n_away[0] == G.AGENT_POINTS
    assert tuple(away[0, 3]) == (0.5, 0.0) and tuple(away[0, G.AGENT_POINTS - 1]) == (0.4, 0.0)
    assert robots.shape == (1, 3, 2) and n_robots[0] == 1
    assert np.isnan(safety[0]).all()  # no velocity measured


def _slide(static: bool) -> float:
    """A static wall's visible end on the wall x = 1 slides 1 cm per 10 ms step toward the robot's
    side (a teammate's occlusion edge moving), from (1, 0.5) to (1, 0.01): the approach speed n·w
    the filter then estimates for it (m/s; n from the point to the robot)."""
    from omniform.control.safety.tracking import HEADER, WX, WY

    prm = build_safety_params(load_scenario("exp1-square"))
    t = G.RobotTables(prm, 1)
    q = np.zeros(2)
    for k in range(50):
        q = np.array([1.0, 0.5 - 0.01 * k])
        away, n_away, robots, n_robots, safety = t.tables(-q[None], np.zeros((0, 2)), np.zeros(2), None,
                                                          np.array([static]))
        G.guard(0, 0.0, 0.0, np.zeros((1, 2)), away, n_away, robots, n_robots, safety, G.no_edges(1))
        t.swap()
    w = t.state[0, HEADER + WX : HEADER + WY + 1]
    return float(-q @ w / np.linalg.norm(q))


def test_a_cluster_edge_is_taken_as_static() -> None:
    # by (E2) the slide along the wall reads, along the oblique normal, as the wall approaching
    # (about 0.5 · sin of the angle between n and the wall, growing as the point nears the robot's
    # side); marked as an edge (E3) the point stays static: exactly 0
    assert _slide(static=False) > 0.05
    assert _slide(static=True) == 0.0


def test_agent_tables_refuse_edge_flags_of_the_wrong_length() -> None:
    t = G.RobotTables(build_safety_params(load_scenario("exp1-square")), 1)
    with pytest.raises(ValueError, match="one flag per away row"):
        t.tables(np.ones((3, 2)), np.zeros((0, 2)), None, None, np.zeros(2, dtype=bool))
