"""Waypoint goals are scored as a path: ``max_path_deviation``, ``waypoints_missed`` and the
``waypoint`` failure (a formation that settles at the final goal without having driven the path)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.reactive.batch import desired_offsets
from omniform.core.types import ST_SUCCESS, ST_WAYPOINT, STATUS_NAMES
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.compile import compile_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.near import new_near, observe_world, robot_pairs


def _score_centroid_path(name: str, centroids: np.ndarray, ref_done: bool) -> np.ndarray:
    """Score robots held in their desired shape around the given centroid at every step."""
    s = load_scenario(name)
    c = compile_scenario(s)
    w = c.world
    n = len(c.desired)
    shape = c.desired - c.desired.mean(axis=0)
    sc = np.zeros(S.score_size(len(c.goal_path)))
    S.score_init(sc)
    dist_err = np.zeros((n, 2))
    cp = np.zeros((n, max(w.n_obstacles, 1), 3))
    pair = np.zeros((n, n))
    near = new_near(n)
    dstar0 = S.formation_constants(c.desired)
    survivors = (c.links.fail_step, c.links.score_from, desired_offsets(c.desired))
    kinds = w.kinds if w.n_obstacles else np.zeros(0, dtype=np.int64)
    p_old = centroids[0] + shape
    total = float(c.ref_cum[-1])
    for step, cen in enumerate(centroids):
        p = np.ascontiguousarray(cen + shape)
        observe_world(p, kinds, w.circles, w.segments, w.seg_range, c.offsets[0], cp, pair)
        robot_pairs(p, 1.0, near)
        going = S.score_step(
            step, p, p_old, cp, near, kinds, w.circles, w.segments, w.seg_range, c.offsets[0], c.nbr,
            c.nbr_cnt,
            c.desired_rel, dstar0, survivors, total if ref_done else 0.0, c.ref_path, c.ref_cum,
            c.goal_path, c.params, sc, dist_err,
        )
        p_old = p
        if not going:
            break
    return sc


def _polyline(points: list[list[float]], step: float) -> np.ndarray:
    """Points every ``step`` m (and every vertex) along a polyline."""
    out = [np.asarray(points[0], dtype=float)]
    for a, b in itertools.pairwise(points):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        k = max(1, math.ceil(np.hypot(*(b - a)) / step))
        out += [a + (b - a) * i / k for i in range(1, k + 1)]
    return np.array(out)


def test_metrics_of_a_hand_computed_centroid_path() -> None:
    # exp1-square's goal: (0,0) → (2,0) → (2,2) → (0,2) → (0,0), waypoint radius max(2·0.1, 0.25)
    # = 0.25 m. The centroid drives (0,0) → (2,0) → (1,1) → (0,2) → (0,0): it cuts corner (2,2)
    # through the square's centre. (1,1) is 1 m from every side, the farthest of the path from the
    # polyline; corner (2,2) is √2 m from the cut (its nearest point is (1,1)); the other corners are
    # driven through.
    path = _polyline([[0, 0], [2, 0], [1, 1], [0, 2], [0, 0]], 0.01)
    settle = np.repeat(path[-1:], 200, axis=0)  # 2 s at the goal: longer than settle_time (1 s)
    sc = _score_centroid_path("exp1-square", np.vstack([path, settle]), ref_done=True)
    assert math.sqrt(sc[S.M_PATH_DEV_SQ]) == pytest.approx(1.0, abs=1e-12)
    assert S.waypoints_missed(sc, 5, 0.25) == 1
    assert math.sqrt(sc[S.N_SCORE + 2]) == pytest.approx(math.sqrt(2.0), abs=1e-12)  # corner (2, 2)
    assert sc[S.N_SCORE + 1] == pytest.approx(0.0, abs=1e-24)  # corner (2, 0) driven through
    # settled at the goal in shape, but a corner was missed: not a success
    assert sc[S.M_STATUS] == ST_WAYPOINT
    assert STATUS_NAMES[ST_WAYPOINT] == "waypoint"
    assert math.isnan(sc[S.M_TIME_TO_GOAL])

    # the same run round the square itself: on the polyline, every corner passed, a success
    path = _polyline([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], 0.01)
    sc = _score_centroid_path("exp1-square", np.vstack([path, settle]), ref_done=True)
    assert math.sqrt(sc[S.M_PATH_DEV_SQ]) == pytest.approx(0.0, abs=1e-12)
    assert S.waypoints_missed(sc, 5, 0.25) == 0
    assert sc[S.M_STATUS] == ST_SUCCESS


def test_deviation_is_measured_from_the_start_centroid() -> None:
    # the polyline starts at the start centroid (0, -1), 1 m from the first waypoint (0, 0): a centroid
    # that goes there straight never deviates, one that starts with a 0.3 m sidestep deviates 0.3 m
    # (the distance of (0.3, −1) from the segment (0, −1)–(0, 0) and from every other leg)
    path = np.vstack([[[0.0, -1.0], [0.3, -1.0]], _polyline([[0.3, -1.0], [0, 0], [2, 0]], 0.01)])
    sc = _score_centroid_path("exp1-square", path, ref_done=False)
    assert math.sqrt(sc[S.M_PATH_DEV_SQ]) == pytest.approx(0.3, abs=1e-12)
    assert sc[S.N_SCORE + 0] == pytest.approx(0.0, abs=1e-24)  # waypoint (0, 0) reached


def test_waypoint_radius_is_documented_formula() -> None:
    assert P.waypoint_radius(0.1) == 0.25
    assert P.waypoint_radius(0.2) == pytest.approx(0.4)
    s = load_scenario("exp1-square")
    assert compile_scenario(s).params[P.WAYPOINT_RADIUS] == 0.25


@pytest.mark.parametrize("engine", ["kernel", "stepper"])
def test_a_cut_corner_is_not_a_success(engine: str) -> None:
    # the reactive reference runs round exp1's square at 0.7 m/s; the formation, pulled by the group
    # term (c_P = 0.3 /s), follows it ~0.4 m inside every corner and reaches the goal in shape
    s = load_scenario("exp1-square", ["goal.speed=0.7"])
    for r in run_batch(s, episodes=2, engine=engine, log_episodes=()).results:
        assert not r.success
        assert r.failure == "waypoint"
        assert r.waypoints_missed == 3
        assert r.max_path_deviation is not None and 0.3 < r.max_path_deviation < 0.6
        assert r.time_to_goal is None and r.failure_position is not None
        assert np.hypot(*r.failure_position) <= 0.1  # ended at the goal


def test_both_engines_score_waypoints_alike() -> None:
    s = load_scenario("exp1-square")
    kern = run_batch(s, episodes=2, engine="kernel", log_episodes=()).results
    step = run_batch(s, episodes=2, engine="stepper", log_episodes=()).results
    for a, b in zip(kern, step, strict=True):
        assert a.success and b.success
        assert a.waypoints_missed == b.waypoints_missed == 0
        assert a.max_path_deviation == pytest.approx(b.max_path_deviation, abs=1e-6)
        # the reactive formation follows the moving reference round the square closely
        assert a.max_path_deviation is not None and a.max_path_deviation < 0.15


def test_point_goal_has_no_path_metrics() -> None:
    r = run_batch(load_scenario("thesis-numerical"), log_episodes=()).results[0]
    assert r.max_path_deviation is None and r.waypoints_missed is None
