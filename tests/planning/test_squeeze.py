"""Formations that squeeze through (``planning.squeeze``): the schedule the planner derives, checked
against geometry worked by hand, the law that tracks it, and the runs it changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario
from omniform.control.reference import cumulative_length, path_shape
from omniform.planning.engage import decide
from omniform.planning.scenario import plan_reference
from omniform.planning.squeeze import prefer, squeeze_path
from omniform.simulation.engine import run_batch
from omniform.world.world import World

#: narrow-gate: walls x = 6, |y| ≥ 1.25; five robots 1 m apart in a line along y, body 0.2 m
GATE_X = 6.0
GATE_HALF = 1.25


def _world(s: object) -> World:
    return World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])  # type: ignore[attr-defined]


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of the points p (..., 2) to the segment a-b (written out, not the library's)."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _gate_plan() -> tuple[object, object]:
    s = load_scenario("narrow-gate")
    start = np.asarray(s.robots.start, dtype=float).mean(axis=0)
    return s, squeeze_path(s, _world(s), start)


def test_path_shape_interpolates_scale_and_rotation_along_the_arc_length() -> None:
    path = np.array([[0.0, 0.0, 1.0, 0.0], [10.0, 0.0, 0.5, math.pi / 2], [20.0, 0.0, 0.5, math.pi / 2]])
    cum = cumulative_length(path)
    np.testing.assert_allclose(cum, [0.0, 10.0, 20.0])
    # halfway up the ramp: σ = 0.75, θ = 45°
    a, b = path_shape(path, cum, 5.0)
    assert (a, b) == pytest.approx((0.75 * math.sqrt(0.5), 0.75 * math.sqrt(0.5)))
    assert path_shape(path, cum, -1.0) == pytest.approx((1.0, 0.0))
    assert path_shape(path, cum, 15.0) == pytest.approx((0.0, 0.5))
    assert path_shape(path, cum, 99.0) == pytest.approx((0.0, 0.5))
    # a plain (W, 2) reference: the formation as designed
    assert path_shape(path[:, :2].copy(), cum, 5.0) == (1.0, 0.0)


def test_the_line_turns_just_enough_to_pass_the_gate_clear_of_the_avoidance_radius() -> None:
    s, sq = _gate_plan()
    assert sq is not None
    # straight through the gate, not round the wall (the disc path is 20.9 m)
    assert sq.length == pytest.approx(14.0, abs=0.2)
    assert np.abs(sq.path[:, 1]).max() < 0.1
    # by hand: the end robots are 2 m from the centre; crossing x = 6 at y ≈ 0 they need
    # 2 cos θ ≤ 1.25 − 0.2 (body) − 0.5 (safe_distance) → θ ≥ 74°: the first 10° step is 80°;
    # scaling cannot do it (2 σ ≤ 0.55 needs σ ≤ 0.28, below σ_min = (0.4 + 0.3) / 1 = 0.7)
    assert sq.rotation == pytest.approx(math.radians(80.0))
    assert sq.scale == 1.0
    # the formation is back to its designed shape before the goal
    assert tuple(sq.path[-1, 2:]) == (1.0, 0.0)
    # every body of the scheduled formation, every 5 cm of path, clears both walls by radius +
    # safe distance (the walls' ends are the only obstacle points near the gate)
    d = np.asarray(s.formation.positions, dtype=float)
    d = d - d.mean(axis=0)
    cum = cumulative_length(sq.path)
    walls = [(np.array([6.0, 1.25]), np.array([6.0, 5.0])), (np.array([6.0, -1.25]), np.array([6.0, -5.0]))]
    for arc in np.arange(0.0, cum[-1], 0.05):
        c = np.array([np.interp(arc, cum, sq.path[:, 0]), np.interp(arc, cum, sq.path[:, 1])])
        a, b = path_shape(sq.path, cum, arc)
        bodies = c + d @ np.array([[a, b], [-b, a]])
        for w0, w1 in walls:
            assert _seg_dist(bodies, w0, w1).min() >= 0.2 + 0.5 - 1e-6, arc
    # the hold covers the stretch where the line as designed would hit a wall (|x − 6| < 0.7)
    ((h0, h1),) = sq.holds
    assert h0 <= GATE_X - 0.7 and h1 >= GATE_X + 0.7


def test_the_decision_takes_the_squeeze_only_when_it_is_clearly_shorter() -> None:
    s, sq = _gate_plan()
    start = np.asarray(s.robots.start, dtype=float).mean(axis=0)
    disc = plan_reference(s, _world(s), start)
    assert disc is not None and disc.length > 1.25 * sq.length  # round the wall's end
    assert prefer(sq, disc.length) and prefer(sq, None)
    assert not prefer(sq, 1.2 * sq.length) and not prefer(None, disc.length)
    d = decide(s)
    assert (d.engaged, d.reason) == (True, "squeeze")
    assert d.squeeze == sq.summary()
    off = decide(load_scenario("narrow-gate", ["planning.squeeze=false"]))
    assert (off.engaged, off.reason, off.squeeze) == (True, "line blocked", None)


@pytest.mark.parametrize(
    "override",
    ["controller.type=dwa", "planning.squeeze=false", "goal.position=[6, 0]", "sensing.mode=lidar"],
)
def test_no_squeeze_for_dwa_switched_off_with_the_goal_in_the_opening_or_a_lidar_turn(override: str) -> None:
    # lidar: scales only, and no scale of the line fits the gate (σ ≥ 0.7 needs 2 σ ≤ 0.55)
    s = load_scenario("narrow-gate", [override])
    start = np.asarray(s.robots.start, dtype=float).mean(axis=0)
    assert squeeze_path(s, _world(s), start) is None


def test_with_lidar_the_scan_tracker_drops_the_designed_shape_when_the_formation_squeezes() -> None:
    from omniform.control.reference import squeezes
    from omniform.core.types import Setup
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.sensors.lidar_sensing import LidarSensing

    def gate(name: str, extra: list[str]) -> float:
        s = load_scenario(name, ["sensing.mode=lidar", *extra])
        c = compile_scenario(s)
        setup = Setup(s, c, c.start[None].copy(), [0])
        return float(LidarSensing(setup).tracker_params.acquire_gate)

    s = load_scenario("hexagon-field", ["sensing.mode=lidar"])
    assert squeezes(compile_scenario(s).ref_path)  # halved through the field in lidar mode too
    assert gate("hexagon-field", []) == 0.0  # the designed hexagon is not where the teammates will be
    assert gate("hexagon-field", ["planning.squeeze=false"]) > 0.0  # round the field: the prior as before


def test_a_payload_turns_but_never_scales_and_its_plate_clears_the_door() -> None:
    s = load_scenario("gate-plate")
    sq = squeeze_path(s, _world(s), np.zeros(2))
    # by hand: across the way the plate is 2.4 m long (1.2 + 0.3 m clearance > the door's 1.15 m
    # half-width) and the bodies 0.8 + 0.29 + 0.3 m from the centre: blocked; turned 90° the plate
    # needs 0.6 + 0.3 and the bodies 0.4 + 0.29 + 0.3 = 0.99 m: the first rotation step that fits
    assert sq is not None and sq.scale == 1.0
    assert sq.rotation == pytest.approx(math.pi / 2)
    # a plate that fits the door as it is (doorway-plate's 1 m plate, 2 m door): nothing to turn
    s = load_scenario("doorway-plate")
    start = np.asarray(s.robots.start, dtype=float).mean(axis=0)
    assert squeeze_path(s, _world(s), start) is None


def test_gate_plate_is_delivered_turned_through_the_door() -> None:
    s = load_scenario("gate-plate")
    r = run_batch(s, episodes=2, seed=0, log_episodes=(0,), engine="kernel")
    assert r.planning["reason"] == "squeeze"
    for e in r.results:
        assert e.success and not e.extras["payload_dropped"]
        assert e.time_to_goal < 45.0  # round the wall (planning.squeeze=false) 66.0 s
    p = r.trajectories[0].positions
    k = int(np.argmin(np.abs(p.mean(axis=1)[:, 0] - 5.0)))
    v = p[k, 0] - p[k, 3]  # desired (0.8, 0): along the way; turned 90°: across it
    assert abs(v[0]) < 0.1 and abs(abs(v[1]) - 0.8) < 0.1


@pytest.mark.parametrize("value", [0, 1.5, -0.2, "small"])
def test_a_bad_min_scale_is_refused_by_name(value: object) -> None:
    with pytest.raises(ScenarioError, match="min_scale"):
        load_scenario("narrow-gate", [f"planning.min_scale={value}"])


def test_narrow_gate_turns_passes_and_re_forms_behind_the_gate() -> None:
    s = load_scenario("narrow-gate")
    r = run_batch(s, episodes=2, seed=0, log_episodes=(0,), engine="kernel")
    assert [x.success for x in r.results] == [True, True]
    assert r.planning["reason"] == "squeeze"
    # straight through at the reference speed: 14.1 m at 0.3 m/s is 47 s (round the wall 72.8 s)
    assert max(x.time_to_goal for x in r.results) < 50.0
    tr = r.trajectories[0]
    p = tr.positions  # (T, N, 2)
    centre = p.mean(axis=1)
    k = int(np.argmax(centre[:, 0] >= GATE_X))
    # at the gate the line is turned to within 20° of the direction of travel, all bodies inside it
    v = p[k, 4] - p[k, 0]
    assert abs(v[1]) < math.sin(math.radians(20.0)) * np.linalg.norm(v)
    near = np.abs(p[:, :, 0] - GATE_X) < 0.2
    assert np.abs(p[:, :, 1][near]).max() < GATE_HALF - 0.2
    # behind it, back in the designed line across the direction of travel
    assert r.results[0].final_formation_error < 0.01


def test_hexagon_field_squeezes_to_half_size_through_the_field() -> None:
    s = load_scenario("hexagon-field")
    d = decide(s)
    assert d.reason == "squeeze" and d.squeeze is not None and d.squeeze["scale"] == 0.5
    r = run_batch(s, episodes=1, seed=0, log_episodes=(0,), engine="kernel")
    assert r.results[0].success and r.results[0].time_to_goal < 60.0  # the way round took 69.5 s
    p = r.trajectories[0].positions
    nominal = np.asarray(s.formation.positions, dtype=float)
    # in the middle of the field the formation is the designed one at half size
    centre = p.mean(axis=1)
    mid = int(np.argmin(np.abs(centre[:, 0] - 7.5)))
    got = np.linalg.norm(p[mid, 1:] - p[mid, :1], axis=-1)
    want = 0.5 * np.linalg.norm(nominal[1:] - nominal[:1], axis=-1)
    np.testing.assert_allclose(got, want, atol=0.1)


def test_the_law_settles_on_the_scaled_and_rotated_shape() -> None:
    """Three robots, no obstacles, a reference that holds A = 0.5 R(90°) at the goal: the team
    settles with p_j − p_i = A (p*_j − p*_i) (hand-computed targets) around the goal."""
    from omniform.config import scenario_from_dict
    from omniform.control.reactive.agent import ReactiveAgent
    from omniform.core.types import RobotObservation

    data = {
        "robots": {"start": [[0, 0], [2, 0], [0, 2]], "radius": 0.1},
        "formation": {"positions": [[0, 0], [2, 0], [0, 2]], "edges": [[0, 1], [1, 2], [2, 0]]},
        "goal": {"position": [1, 1]},
        "controller": {"safety": {"enabled": False}},
        "planning": {"enabled": False},
    }
    s = scenario_from_dict(data)
    agents = [ReactiveAgent(s, i) for i in range(3)]
    held = np.array([[1.0, 1.0, 0.5, math.pi / 2], [1.0 + 1e-6, 1.0, 0.5, math.pi / 2]])
    for a in agents:
        a.follow(held)
    p = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    dt = float(s.sim.dt)
    for _ in range(int(40.0 / dt)):
        c = p.mean(axis=0)
        u = np.zeros_like(p)
        for i, a in enumerate(agents):
            rel = np.array([p[j] - p[i] for j in a.neighbours])
            obs = RobotObservation(
                p[i].copy(), rel, away=np.zeros((0, 2)), robots=np.zeros((0, 2)), centroid=c
            )
            u[i] = a.step(obs, dt)
        p = p + dt * u
    # A (x, y) = 0.5 (−y, x): robot 1's offset (2, 0) from robot 0 becomes (0, 1), robot 2's
    # (0, 2) becomes (−1, 0)
    np.testing.assert_allclose(p[1] - p[0], [0.0, 1.0], atol=0.01)
    np.testing.assert_allclose(p[2] - p[0], [-1.0, 0.0], atol=0.01)
    np.testing.assert_allclose(p.mean(axis=0), [1.0, 1.0], atol=0.02)


def test_a_hold_that_ends_near_the_goal_re_forms_by_the_goal() -> None:
    """Six robots 1.49 m apart in a line (7.5 m long) turn into a column for a 2.02 m gate 4 m
    before the goal: the ramp back is cut at the goal, and the formation is the designed one there."""
    from omniform.config import scenario_from_dict

    data = {
        "robots": {"start_centroid": [0, 0], "radius": 0.2},
        "formation": {"shape": {"type": "line", "n": 6, "spacing": 1.49}, "graph": "knn(3)"},
        "goal": {"position": [14, 0]},
        "world": {"obstacles": [
            {"segment": {"from": [6, 1.21], "to": [6, 13.21]}},
            {"segment": {"from": [6, -0.81], "to": [6, -12.81]}},
        ]},
    }  # fmt: skip
    s = scenario_from_dict(data)
    sq = squeeze_path(s, _world(s), np.zeros(2))
    assert sq is not None and sq.rotation == pytest.approx(math.pi / 2)
    assert tuple(sq.path[-1, 2:]) == (1.0, 0.0) and sq.holds[0, 1] < sq.length


def test_the_run_table_says_what_the_formation_does() -> None:
    from omniform.experiments.summary import planning_line

    line = planning_line(decide(load_scenario("narrow-gate")).summary("auto"))
    assert line.startswith("planning   auto: engaged (squeeze:")
    assert line.endswith("; the formation turns 80° and scales to 1)")


def test_a_squeezed_reference_reaches_the_envs_and_the_logs_as_points() -> None:
    from omniform.envs.formation import FormationEnv

    env = FormationEnv("narrow-gate")
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    assert np.all(np.isfinite(obs))
    r = run_batch(load_scenario("narrow-gate", ["sim.t_max=5"]), episodes=1, seed=0, log_episodes=(0,))
    assert r.trajectories[0].planned_path.shape[1] == 2  # (x, y); the schedule is in the summary
