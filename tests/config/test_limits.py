"""Every size and rate has a bound, refused by name; the physics cross-checks hold at their edges."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omniform.config import ScenarioError, load_scenario, scenario_from_dict
from omniform.config import limits as L  # noqa: N812
from omniform.config.checks import scenario_warnings
from omniform.config.random_obstacles import RandomObstaclesConfig, impossible

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

BASE: dict[str, Any] = {
    "robots": {"start": [[0, 0], [1, 0], [0, 1]]},
    "formation": {"positions": [[0, 0], [1, 0], [0, 1]]},
    "goal": {"position": [10, 0]},
}


def _with(path: str, value: Any, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    for key, v in [*(extra or {}).items(), (path, value)]:
        node = data
        *head, last = key.split(".")
        for part in head:
            node = node.setdefault(part, {})
        node[last] = v
    return data


def _problems(data: dict[str, Any]) -> list[tuple[str, str]]:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    return err.value.problems


#: (key, the largest accepted value, other keys the check needs)
INT_BOUNDS: list[tuple[str, int, dict[str, Any]]] = [
    ("sim.episodes", L.MAX_EPISODES, {}),
    ("sim.seed", L.MAX_SEED, {}),
    ("robots.max_start_redraws", L.MAX_START_REDRAWS, {}),
    ("sensing.lidar.beams", 100_000, {}),
    ("sensing.lidar.noise_seed", L.MAX_SEED, {}),
    ("sensing.perception.max_obstacles", 100_000, {}),
]


@pytest.mark.parametrize(("key", "bound", "extra"), INT_BOUNDS, ids=[b[0] for b in INT_BOUNDS])
@SETTINGS
@given(over=st.integers(1, 10**30))
def test_an_integer_beyond_its_bound_is_refused_by_name(
    key: str, bound: int, extra: dict[str, Any], over: int
) -> None:
    scenario_from_dict(_with(key, bound, extra))  # the bound itself is allowed
    problems = _problems(_with(key, bound + over, extra))
    assert [p for p, _ in problems] == [key]
    assert f"<= {bound}" in problems[0][1]


@SETTINGS
@given(dt_exp=st.floats(-12, -4.5), t_max_exp=st.floats(2.1, 15))
def test_a_horizon_beyond_1e7_steps_names_dt_or_t_max(dt_exp: float, t_max_exp: float) -> None:
    dt, t_max = 10.0**dt_exp, 10.0**t_max_exp
    steps = t_max / dt
    data = _with("sim", {"dt": dt, "t_max": t_max})
    if steps <= L.MAX_STEPS:
        scenario_from_dict(data)
        return
    (path, msg), *rest = _problems(data)
    assert not rest
    # the horizon is blamed when the default 0.01 s step could not cover it either
    assert path == ("sim.t_max" if t_max > L.MAX_STEPS * 0.01 else "sim.dt")
    assert f"{steps:.3g} steps per episode" in msg


def test_the_lidar_rate_is_at_most_one_scan_per_step() -> None:
    lidar = {"sensing.mode": "lidar", "sim.dt": 0.01}
    scenario_from_dict(_with("sensing.lidar.rate_hz", 100.0, lidar))
    (path, msg), *_ = _problems(_with("sensing.lidar.rate_hz", 100.5, lidar))
    assert path == "sensing.lidar.rate_hz" and "at most 1/sim.dt = 100 Hz" in msg
    # ideal sensing never scans: the rate does not matter
    scenario_from_dict(_with("sensing.lidar.rate_hz", 1e9))


@pytest.mark.parametrize(
    ("key", "value", "extra", "needle"),
    [
        ("controller.dwa.samples", [100, 100, 11], {}, "at most 100000 per decision"),
        ("controller.dwa.horizon", 1001, {}, "1001 steps x 1000 samples"),
        ("controller.dwa.costmap_resolution", 0.005, {}, "1.2e+03 cells per side"),
        ("controller.dwa.obstacle_memory", 100.1, {}, "at most 1000"),
        ("mujoco.video_size", [4112, 480], {}, "at most 4096 pixels"),
        ("mujoco.timestep", 1e-6, {"backend": "mujoco"}, "1e+04 physics steps per sim.dt"),
        ("mujoco.body_mass", 1e-20, {"backend": "mujoco"}, "MuJoCo needs bodies above"),
        ("planning.resolution", 1e-4, {"planning.enabled": True}, "cells over the"),
        ("sensing.lidar.noise_sd_rel", 1.01, {}, "<= 1"),
    ],
)
def test_sizes_of_the_parts_are_bounded(key: str, value: Any, extra: dict[str, Any], needle: str) -> None:
    problems = _problems(_with(key, value, extra))
    assert [p for p, _ in problems] == [key] and needle in problems[0][1]


def test_the_dwa_bounds_accept_the_defaults_times_fifty() -> None:
    # 1000 samples x 1000 steps is the work bound exactly; 1000 cells per side the costmap bound
    s = scenario_from_dict(
        _with("controller.dwa", {"horizon": 1000, "costmap_size": 50, "costmap_resolution": 0.05})
    )
    assert s.controller.dwa.n_samples * s.controller.dwa.horizon == L.MAX_DWA_WORK


# --------------------------------------------------------------------------------------------
# Physics cross-checks


def test_formation_stability_bound_is_two_over_lambda() -> None:
    # thesis cycle 0-1-3-2-0 with unit weights: lambda_max(L) = 4, so c_f = 10 is stable below dt = 0.05
    thesis = ["controller.variant=thesis"]
    assert load_scenario("thesis-numerical", [*thesis, "sim.dt=0.0499", "sim.t_max=100"])
    with pytest.raises(ScenarioError) as err:
        load_scenario("thesis-numerical", [*thesis, "sim.dt=0.0501", "sim.t_max=100"])
    (path, msg), *rest = err.value.problems
    assert not rest and path == "sim.dt"
    assert "T·λ_max(C·L) = 2" in msg and "c_f = 10" in msg and "λ_max(L) = 4" in msg and "T < 0.05 s" in msg
    # the default variant bounds c_f by the period (sampled_gain): dt = 1 s is slow but stable
    assert load_scenario("thesis-numerical", ["sim.dt=1"])


def test_lidar_without_broadcast_bounds_by_the_scan_period() -> None:
    base = ["controller.variant=thesis", "sensing.mode=lidar", "sensing.perception.broadcast_motion=false"]
    # scan period 1/5.5 s with c_f = 10 and lambda_max = 4: 7.3 >= 2
    with pytest.raises(ScenarioError) as err:
        load_scenario("thesis-numerical", base)
    (path, msg), *_ = err.value.problems
    assert path == "sensing.lidar.rate_hz" and "T·λ_max(C·L) = 7.27" in msg
    assert load_scenario("thesis-numerical", [*base, "controller.gains.c_f=2.7"])


def _slack(n: int, edges: int, tol: float, ftol: float) -> float:
    return tol + math.sqrt((n - 1) * edges) * ftol


def test_robots_places_at_the_goal_inside_an_obstacle() -> None:
    # three robots, complete graph (E = 3): slack = 0.2 + sqrt(6) * 0.1 = 0.445 m
    slack = _slack(3, 3, 0.2, 0.1)
    # robot 0's place at the goal (10, 0) is (10 - 1/3, -1/3); a circle of radius r around it
    # covers it r deep
    place = (10 - 1 / 3, -1 / 3)
    world = {"obstacles": [{"circle": {"center": list(place), "radius": slack + 0.01}}]}
    (path, msg), *rest = _problems(_with("world", world))
    assert not rest and path == "goal.position" and "cannot succeed" in msg and "robot 0" in msg
    assert f"{slack:.6g} m" in msg
    world["obstacles"][0]["circle"]["radius"] = slack - 0.01
    s = scenario_from_dict(_with("world", world))
    (wpath, wmsg), *_ = scenario_warnings(s)
    assert wpath == "goal.position" and "overlaps world.obstacles[0]" in wmsg


def test_a_goal_the_formation_must_straddle_is_a_warning_not_an_error() -> None:
    s = load_scenario("thesis-numerical", ["goal.position=[4,7]"])
    assert any(p == "goal.position" and "straddle" in m for p, m in scenario_warnings(s))


def test_waypoint_inside_an_obstacle_is_a_warning() -> None:
    world = {"obstacles": [{"circle": {"center": [5, 0], "radius": 2.0}}]}
    s = scenario_from_dict(_with("goal", {"waypoints": [[5, 0], [10, 0]]}, {"world": world}))
    assert any(p == "goal.waypoints[0]" and "cannot pass" in m for p, m in scenario_warnings(s))


def test_tolerance_larger_than_the_world_and_covering_the_start() -> None:
    # starts (0,0), (1,0), (0,1) and the goal (10, 0): the box is 10 x 1 m, sqrt(101) = 10.05 m across
    (path, msg), *_ = _problems(_with("goal.tolerance", 10.06))
    assert path == "goal.tolerance" and "10.0499 m across" in msg
    s = scenario_from_dict(_with("goal.tolerance", 10.0))  # the start centroid is 9.67 m away
    assert any(p == "goal.tolerance" and "covers the start centroid" in m for p, m in scenario_warnings(s))


def test_planning_bounds_must_hold_start_and_goal() -> None:
    plan = {"planning.enabled": True}
    (path, msg), *_ = _problems(_with("planning.bounds", [[-1, -1], [9, 2]], plan))
    assert path == "planning.bounds" and "goal point 0 (10, 0) lies outside" in msg
    scenario_from_dict(_with("planning.bounds", [[-1, -1], [11, 2]], plan))
    off = {"planning.enabled": False}
    scenario_from_dict(_with("planning.bounds", [[-1, -1], [9, 2]], off))  # not planning: unused
    # auto (the default) may plan: the bounds are checked
    assert _problems(_with("planning.bounds", [[-1, -1], [9, 2]]))[0][0] == "planning.bounds"


def test_lidar_warnings_say_why() -> None:
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar", "sensing.lidar.beams=1"])
    assert any(p == "sensing.lidar.beams" and "fall between beams" in m for p, m in scenario_warnings(s))
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar", "sensing.lidar.max_range=2.5"])
    assert any(p == "sensing.lidar.max_range" for p, _ in scenario_warnings(s))
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar", "sensing.lidar.noise_sd_rel=0.2"])
    assert any(p == "sensing.lidar.noise_sd_rel" for p, _ in scenario_warnings(s))
    # the thesis' point robots: nothing within the lidar's min_range (0.15 m) is seen, body or not
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar"])
    assert [p for p, _ in scenario_warnings(s)] == ["sensing.lidar.min_range"]
    assert "0.15 m reaches 0.15 m beyond the robot's body" in scenario_warnings(s)[0][1]
    body = load_scenario("thesis-numerical", ["sensing.mode=lidar", "robots.radius=0.15"])
    assert scenario_warnings(body) == []
    # the band counts from the lidar: mounted 0.1 m off the centre, the body's near edge is 0.05 m away
    off = load_scenario("thesis-numerical", ["sensing.mode=lidar", "robots.radius=0.15",
                                             "sensing.lidar.mount_offset=[0.1,0]"])  # fmt: skip
    assert "0.15 m reaches 0.1 m beyond" in dict(scenario_warnings(off))["sensing.lidar.min_range"]
    assert scenario_warnings(load_scenario("exp1-square", ["sensing.mode=lidar"])) == []


def test_settle_time_beyond_the_horizon_is_a_warning() -> None:
    s = load_scenario("thesis-numerical", ["sim.t_max=0.5"])
    assert any(p == "success.settle_time" for p, _ in scenario_warnings(s))


# --------------------------------------------------------------------------------------------
# The random obstacle field


def _reference_field(
    spec: Any, starts: list[list[float]], robot_radius: float, goals: list[list[float]], fixed: list[Any]
) -> list[tuple[tuple[float, float], float]] | None:
    """The field drawn one scalar at a time and tested against every circle (the readable form)."""
    rng = np.random.default_rng(spec.seed)
    (x0, y0), (x1, y1) = spec.area
    lo, hi = spec.radius
    keep = [(tuple(p), robot_radius) for p in starts] + [(tuple(p), 0.0) for p in goals]
    placed: list[tuple[tuple[float, float], float]] = []
    for _ in range(spec.max_attempts):
        if len(placed) == spec.count:
            break
        cx, cy = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        r = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        if any(math.hypot(cx - p[0], cy - p[1]) - r - pr < spec.clear_of_start_and_goal for p, pr in keep):
            continue
        if any(math.hypot(cx - c[0], cy - c[1]) - r - cr < spec.min_gap for c, cr in placed):
            continue
        if min((o.signed_distance((cx, cy)) for o in fixed), default=math.inf) - r < spec.min_gap:
            continue
        placed.append(((cx, cy), r))
    return placed if len(placed) == spec.count else None


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32),
    count=st.integers(1, 40),
    radius=st.sampled_from([0.3, [0.1, 0.5], [0.2, 0.2]]),
    gap=st.floats(0, 1.5),
    explicit=st.booleans(),
)
def test_the_bucketed_field_draws_what_the_plain_loop_draws(
    seed: int, count: int, radius: Any, gap: float, explicit: bool
) -> None:
    obstacles = (
        [{"circle": {"center": [6, 0], "radius": 1.0}}, {"polygon": [[3, -3], [4, -3], [4, -2]]}]
        if explicit
        else []
    )
    field = {"count": count, "radius": radius, "area": [[1, -4], [11, 4]], "seed": seed, "min_gap": gap}
    field["max_attempts"] = 3000
    data = _with("world", {"obstacles": obstacles, "random_obstacles": field})
    try:
        s = scenario_from_dict(data)
        got = [(o.circle.center, o.circle.radius) for o in s.world.obstacles[len(obstacles) :] if o.circle]
    except ScenarioError as err:
        assert err.problems[0][0] == "world.random_obstacles"
        got = None
    cfg = RandomObstaclesConfig.model_validate(field)
    fixed = scenario_from_dict(_with("world", {"obstacles": obstacles})).world.obstacles
    want = None if impossible(cfg) else _reference_field(cfg, BASE["robots"]["start"], 0.0, [[10, 0]], fixed)
    assert got == want


def test_a_field_that_cannot_fit_by_area_is_refused_at_once() -> None:
    field = {"count": 10_000, "radius": 0.5, "area": [[0, 0], [10, 10]], "max_attempts": 10**6}
    (path, msg), *_ = _problems(_with("world.random_obstacles", field))
    # 10^4 discs of radius 0.5 need 7854 m^2; the area grown by 0.5 m offers 11 x 11 = 121 m^2
    assert path == "world.random_obstacles" and "7854 m^2" in msg and "121 m^2" in msg
