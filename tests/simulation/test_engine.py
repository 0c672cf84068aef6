"""The batch engine: closed-form convergence, reproducibility, outcomes."""

import copy
import dataclasses

import numpy as np
import pytest
from tests.reference.cases import PINNED

from omniform.config import load_scenario
from omniform.formation.graph import algebraic_connectivity, laplacian
from omniform.simulation.engine import run_batch

from .conftest import SQUARE, make


def _formation_only(start, c_f=1.0, t_max=3.0):
    d = copy.deepcopy(SQUARE)
    d["robots"]["start"] = start
    # the equations alone: no safety filter (its speed limit would cut the exponential decay)
    d["controller"] = {
        "gains": {"c_f": c_f},
        "terms": {"group": False, "avoidance": False},
        "safety": {"enabled": False},
    }
    d["actuator"] = {"enabled": False}
    d["sim"] = {"t_max": t_max, "dt": 0.001, "log_every": 10}
    return make(d)


def test_shape_error_decays_at_cf_lambda2():
    """Without obstacles δ' = −c_f (L ⊗ I) δ, so a deviation along the Fiedler vector decays as
    exp(−c_f λ₂ t)."""
    s = _formation_only(SQUARE["robots"]["start"])
    lap = laplacian(4, s.formation.edge_array(), s.formation.weight_array())
    lam2 = algebraic_connectivity(lap)
    assert lam2 == pytest.approx(2.0)  # 4-cycle: eigenvalues 0, 2, 2, 4
    _, v = np.linalg.eigh(lap)
    fiedler = v[:, 1]
    start = np.asarray(SQUARE["formation"]["positions"], float) + 0.3 * np.c_[fiedler, -fiedler]
    s = _formation_only(start.tolist(), c_f=1.5)
    traj = run_batch(s, log_episodes=(0,)).trajectories[0]
    ratio = traj.formation_error / traj.formation_error[0]
    expected = np.exp(-1.5 * lam2 * traj.t)
    mask = traj.t < 2.0
    assert ratio[mask] == pytest.approx(expected[mask], rel=0.01, abs=1e-4)


def test_generic_start_decays_no_slower_than_lambda2():
    rng = np.random.default_rng(3)
    start = (np.asarray(SQUARE["formation"]["positions"], float) + rng.normal(0, 0.5, (4, 2))).tolist()
    traj = run_batch(_formation_only(start, c_f=2.0), log_episodes=(0,)).trajectories[0]
    e = traj.formation_error
    late = (traj.t > 1.0) & (traj.t < 2.5)
    rate = -np.polyfit(traj.t[late], np.log(e[late]), 1)[0]
    assert rate == pytest.approx(2.0 * 2.0, rel=0.03)  # slowest mode dominates: c_f λ₂


def test_batch_equals_single_runs(thesis):
    s = make(
        {
            **thesis.model_dump(by_alias=True),
            "robots": {**thesis.robots.model_dump(), "start_noise_sd": 1.0},
            "sim": {**thesis.sim.model_dump(), "t_max": 60.0},
        }
    )
    batch = run_batch(s, episodes=6, seed=40, log_episodes=(3,))
    for r in batch.results:
        single = run_batch(s, episodes=1, seed=r.seed, log_episodes=(0,))
        a = dataclasses.asdict(r)
        b = dataclasses.asdict(single.results[0])
        a.pop("episode")
        b.pop("episode")
        assert a == b
        if r.episode == 3:
            np.testing.assert_array_equal(batch.trajectories[3].positions, single.trajectories[0].positions)


def test_thesis_numerical_default_succeeds(thesis):
    r = run_batch(thesis).results[0]
    assert r.success and r.failure is None
    assert r.min_obstacle_clearance > 0
    assert r.final_formation_error < 0.05
    assert 10 < r.time_to_goal < 120


def test_thesis_variant_winds_up_zeta(thesis):
    """The equations as written: ζ keeps what every encounter added (no leak), so the formation
    is pushed far past the goal."""
    # the numerical example with the Nexus' 1 m/s² rate limit and goal (-1, -1) (as before issue 18;
    # without them the thesis variant succeeds in about 44 % of the draws, Table 5.1)
    pinned = load_scenario("thesis-numerical", list(PINNED["thesis-numerical"]))
    s = make(
        {
            **pinned.model_dump(by_alias=True),
            "controller": {**pinned.controller.model_dump(), "variant": "thesis"},
        }
    )
    out = run_batch(s, log_episodes=(0,))
    traj = out.trajectories[0]
    assert not out.results[0].success
    assert np.linalg.norm(traj.zeta[-1].mean(axis=0)) > 10.0


def test_default_variant_success_rate_with_start_noise(thesis):
    d = thesis.model_dump(by_alias=True)
    d["robots"]["start_noise_sd"] = 1.0
    d["sim"]["dt"] = 0.01  # the law's behaviour, not the thesis' 1 ms integration, is checked here
    out = run_batch(make(d), episodes=400, seed=1000)
    assert out.success_rate >= 0.98
    assert all(r.failure != "collision" for r in out.results)


def test_collision_reported_when_avoidance_off():
    d = copy.deepcopy(SQUARE)
    d["robots"]["start"] = [[-4, 0], [-4, 1], [-3, 0], [-3, 1]]
    d["goal"] = {"position": [4.5, 0.5]}
    # slightly off the centre line: a perfectly symmetric head-on approach splits the formation
    # around a wide obstacle and stalls (see docs/controller.md)
    d["world"] = {"obstacles": [{"circle": {"center": [0.5, 0.2], "radius": 0.8}}]}
    d["planning"] = {"enabled": False}  # the reactive law alone (auto would plan around it)
    d["controller"] = {"terms": {"avoidance": False}, "safety": {"enabled": False}}
    d["sim"] = {"t_max": 60}
    r = run_batch(make(d)).results[0]
    assert r.failure == "collision"
    assert r.min_obstacle_clearance < 0
    d["controller"] = {}
    r = run_batch(make(d)).results[0]
    assert r.success and r.min_obstacle_clearance > 0
    # without the avoidance term the safety filter alone keeps the bodies off the obstacle
    d["controller"] = {"terms": {"avoidance": False}}
    r = run_batch(make(d)).results[0]
    assert r.failure != "collision" and r.min_obstacle_clearance > 0


def test_point_robot_cannot_jump_a_wall():
    d = copy.deepcopy(SQUARE)
    d["robots"]["start"] = [[-2, 0], [-2, 1], [-1, 0], [-1, 1]]
    d["goal"] = {"position": [3.5, 0.5]}
    d["world"] = {"obstacles": [{"segment": {"from": [1.0, -5], "to": [1.0, 5]}}]}
    d["planning"] = {"enabled": False}  # the reactive law alone (auto would plan around it)
    d["controller"] = {"terms": {"avoidance": False}, "safety": {"enabled": False}}
    d["sim"] = {"t_max": 30}
    r = run_batch(make(d)).results[0]
    assert r.failure == "collision"
    # the safety filter stops them at the wall instead (nothing pulls them around it)
    d["controller"] = {"terms": {"avoidance": False}}
    r = run_batch(make(d)).results[0]
    assert r.failure != "collision" and r.min_obstacle_clearance > 0


def test_stall_when_goal_is_straight_behind_an_obstacle():
    """Radial-only avoidance (no tangential fix) stops in front of a wide obstacle: reported as
    stalled, with the place."""
    d = copy.deepcopy(SQUARE)
    d["robots"]["start"] = [[-4, 0], [-4, 1], [-3, 0], [-3, 1]]
    d["goal"] = {"position": [5.5, 0.5]}
    d["world"] = {"obstacles": [{"polygon": [[0, -3], [1, -3], [1, 4], [0, 4]]}]}
    d["planning"] = {"enabled": False}  # the reactive law alone (auto would plan around it)
    d["controller"] = {"fixes": {"tangential": 0.0}}
    d["success"] = {"stall_time": 10}
    d["sim"] = {"t_max": 100}
    r = run_batch(make(d)).results[0]
    assert r.failure == "stalled"
    assert r.failure_position[0] < 0.0


def test_start_noise_redraws_out_of_obstacles():
    d = copy.deepcopy(SQUARE)
    d["robots"]["start_noise_sd"] = 1.5
    d["robots"]["radius"] = 0.1
    d["robots"]["start"] = [[-3, 0], [-3, 1], [-2, 0], [-2, 1]]
    d["world"] = {"obstacles": [{"circle": {"center": [-2.5, 0.5], "radius": 1.2}}]}
    d["goal"] = {"position": [3, 0.5]}
    d["sim"] = {"t_max": 1}
    out = run_batch(make(d), episodes=50)
    assert sum(r.start_redraws for r in out.results) > 0
    assert all(r.failure != "collision" for r in out.results)


def test_centroid_sources_reach_the_goal(thesis):
    for source in ("local", "consensus"):
        d = thesis.model_dump(by_alias=True)
        d["controller"]["centroid"] = source
        r = run_batch(make(d)).results[0]
        assert r.success, source


def test_waypoints_are_followed():
    d = copy.deepcopy(SQUARE)
    d["robots"]["start"] = [[-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]]
    d["goal"] = {"waypoints": [[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], "speed": 0.2, "tolerance": 0.1}
    d["sim"] = {"t_max": 120}
    out = run_batch(make(d), log_episodes=(0,))
    r = out.results[0]
    assert r.success
    c = out.trajectories[0].centroid
    assert c[:, 0].max() > 1.8 and c[:, 1].max() > 1.8  # went round the square, not straight home
    assert r.time_to_goal > 8 / 0.2 * 0.9
