"""``planning.takeover``: with ``enabled: auto`` and the straight line free the reactive controller
(or the DWA) runs alone, and the planner takes over only when the team stalls — a door that closes
on the free line (the built-in ``closing-door``) is passed, every episode that never stalls runs as
before."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict
from omniform.config.planning import FOOTPRINT_MARGIN
from omniform.planning import takeover as TK  # noqa: N812
from omniform.planning.engage import decide
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.engine import run_batch
from omniform.world.world import World


def _episode(r: object) -> dict[str, object]:
    d = dict(vars(r))
    extras: dict[str, object] = d["extras"]  # type: ignore[assignment]
    d["extras"] = {k: v for k, v in extras.items() if not k.startswith("takeover")}
    return d


def test_closing_door_stalls_alone_and_passes_when_the_planner_takes_over() -> None:
    s = load_scenario("closing-door")
    alone = run_batch(load_scenario("closing-door", ["planning.takeover=null"]), episodes=4, seed=3)
    helped = run_batch(s, episodes=4, seed=3)
    assert [r.failure for r in alone.results] == ["stalled"] * 4
    assert alone.planning["takeover"] is None
    assert helped.planning["takeover"] == 10.0 and helped.planning["takeovers"] == 4
    assert all(r.success for r in helped.results)
    for a, h in zip(alone.results, helped.results, strict=True):
        t = h.extras["takeover_time_s"]
        assert h.extras["takeovers"] == 1 and h.extras["takeover_no_path"] == 0
        # the stall stop ends the lone run stall_time after the last progress, the takeover comes
        # planning.takeover after it: 30 − 10 = 20 s earlier (to the step)
        assert a.end_time - t == pytest.approx(20.0, abs=0.02)
        assert h.min_obstacle_clearance is not None and h.min_obstacle_clearance > 0.0
    # until the takeover the two runs are the same run: the logged positions agree bit for bit
    ta, th = alone.trajectories[0], helped.trajectories[0]
    t0 = helped.results[0].extras["takeover_time_s"]
    k = int(np.searchsorted(th.t, t0))
    assert k > 100
    np.testing.assert_array_equal(ta.positions[:k], th.positions[:k])
    assert not np.array_equal(ta.positions[k + 50 : k + 60], th.positions[k + 50 : k + 60])


def test_the_dwa_team_is_taken_over_as_well() -> None:
    """The DWA alone stalls in front of the door as the reactive law does; the planner's path out of
    the U becomes the path it follows (its stops the goal points not yet passed)."""
    alone = run_batch(load_scenario("closing-door", ["controller.type=dwa", "planning.takeover=null"]),
                      episodes=3, seed=3, log_episodes=())  # fmt: skip
    helped = run_batch(load_scenario("closing-door", ["controller.type=dwa"]), episodes=3, seed=3)
    assert [r.failure for r in alone.results] == ["stalled"] * 3
    assert alone.planning["takeover"] is None
    assert helped.planning["takeover"] == 10.0 and helped.planning["takeovers"] == 3
    for a, h in zip(alone.results, helped.results, strict=True):
        assert h.success, h.failure
        assert h.extras["takeovers"] >= 1 and h.extras["takeover_no_path"] == 0
        # the first takeover comes planning.takeover after the last progress, the lone run's stall
        # stop stall_time after it: 30 − 10 = 20 s earlier
        assert a.end_time - h.extras["takeover_time_s"] == pytest.approx(20.0, abs=0.02)
        assert h.min_obstacle_clearance is not None and h.min_obstacle_clearance > 0.0
    # the centroid went round an arm of the U (y = ±2), not through the doorway (|y| < 1.5)
    centroid = helped.trajectories[0].positions.mean(axis=1)
    assert np.abs(centroid[:, 1]).max() > 2.0


def test_the_run_table_says_the_planner_took_over() -> None:
    from omniform.experiments.summary import planning_line, summary_table

    batch = run_batch(load_scenario("closing-door"), episodes=2, seed=3, log_episodes=())
    line = planning_line(batch.planning, 2)
    assert line.startswith("planning   auto: not engaged (line free:")
    assert line.endswith("); takeover after 10 s without progress: 2 of 2 episodes")
    assert line in summary_table(batch).splitlines()
    off = run_batch(load_scenario("closing-door", ["planning.takeover=null"]), episodes=1, seed=3)
    assert "takeover" not in planning_line(off.planning, 1)


def test_episodes_that_never_stall_run_exactly_as_without_a_takeover() -> None:
    # walkers cross the free line; the team waits for them now and then, never 10 s
    on = run_batch(load_scenario("crossing"), episodes=12, seed=40, log_episodes=())
    plain = load_scenario("crossing", ["planning.takeover=null"])
    off = run_batch(plain, episodes=12, seed=40, log_episodes=())
    assert on.planning["reason"] == "line free" and on.planning["takeover"] == 10.0
    assert on.planning["takeovers"] == 0
    assert [_episode(r) for r in on.results] == [_episode(r) for r in off.results]


def _around_disc(a: np.ndarray, b: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """Shortest length from a to b around a disc (closed form: two tangents and the arc between)."""
    da = float(np.hypot(*(a - centre)))
    db = float(np.hypot(*(b - centre)))
    phi = math.acos(float(np.dot(a - centre, b - centre)) / (da * db))
    arc = phi - math.acos(radius / da) - math.acos(radius / db)
    tangents = math.sqrt(da * da - radius * radius) + math.sqrt(db * db - radius * radius)
    return tangents + radius * max(arc, 0.0)


def _disc_world(moving: bool) -> tuple[object, World]:
    obstacle: dict[str, object] = {"circle": {"center": [5.0, 0.0], "radius": 1.0}}
    if moving:
        obstacle["motion"] = {"velocity": [0.0, 0.1]}
    s = scenario_from_dict({
        "robots": {"start": [[0.0, -0.3], [0.0, 0.3]], "radius": 0.2},
        "formation": {"positions": [[0.0, -0.3], [0.0, 0.3]], "edges": [[0, 1]]},
        "goal": {"position": [10.0, 0.0], "tolerance": 0.1},
        "world": {"obstacles": [obstacle]},
        "planning": {"resolution": 0.05},
    })  # fmt: skip
    return s, World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])


def test_the_takeover_path_goes_around_a_moving_obstacle_where_it_stands() -> None:
    s, world = _disc_world(moving=True)
    tables = TK.takeover_tables(s, world)  # type: ignore[arg-type]
    assert tables is not None
    fr = tables[1]
    foot = fr[TK.BLOCK] - fr[TK.RES] / math.sqrt(2.0)  # the footprint: 0.3 + body 0.2 + the planner's margin
    assert foot == pytest.approx(0.5 + FOOTPRINT_MARGIN)
    w = world
    # the disc (moving) is not in the static map: 3 m to the side, the path is the straight line
    side = np.array([[0.0, 3.0]])
    path, cum = TK.plan_from(tables, 0.0, 0.0, 0, w.kinds, w.circles, w.segments, w.seg_range, side)
    # joined at the exact ends through their cells' centres (each within res/√2), as the planner's
    assert 10.0 - 1e-9 <= cum[-1] <= 10.0 + 2.0 * math.sqrt(2.0) * fr[TK.RES]
    # the disc where it stands: around it, no shorter than around its inflated disc, and close to it
    off = np.array([[0.0, 0.0]])
    path, cum = TK.plan_from(tables, 0.0, 0.0, 0, w.kinds, w.circles, w.segments, w.seg_range, off)
    lo = _around_disc(np.zeros(2), np.array([10.0, 0.0]), np.array([5.0, 0.0]), 1.0 + foot)
    hi = _around_disc(np.zeros(2), np.array([10.0, 0.0]), np.array([5.0, 0.0]), 1.0 + foot + 3 * fr[TK.RES])
    assert lo - 1e-9 <= cum[-1] <= 1.02 * hi
    assert np.allclose(np.diff(cum), np.hypot(*np.diff(path, axis=0).T))
    # every point of the path (sampled at 1 cm) clears the disc by the footprint
    t = np.linspace(0.0, 1.0, 200)[:, None]
    samples = np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(path)])
    assert np.hypot(*(samples - [5.0, 0.0]).T).min() > 1.0 + foot


def test_no_path_is_an_empty_one() -> None:
    s, world = _disc_world(moving=True)
    tables = TK.takeover_tables(s, world)  # type: ignore[arg-type]
    assert tables is not None
    w = world
    # the centroid on the disc's centre, 1.5 m from the free cells: the path starts there and leaves
    # through the nearest free cell (within the 2 m start snap)
    here = np.zeros((1, 2))
    path, cum = TK.plan_from(tables, 5.0, 0.0, 0, w.kinds, w.circles, w.segments, w.seg_range, here)
    assert np.array_equal(path[0], [5.0, 0.0]) and np.array_equal(path[-1], [10.0, 0.0])
    assert np.hypot(*(path[1] - [5.0, 0.0])) > 1.5
    # a static disc of radius 4 around the centroid: farther than the snap from any free cell
    big = scenario_from_dict({
        "robots": {"start": [[0.0, -0.3], [0.0, 0.3]], "radius": 0.2},
        "formation": {"positions": [[0.0, -0.3], [0.0, 0.3]], "edges": [[0, 1]]},
        "goal": {"position": [10.0, 0.0]},
        "world": {"obstacles": [{"circle": {"center": [5.0, 0.0], "radius": 4.0}}]},
    })  # fmt: skip
    bw = World.from_obstacles([o.model_dump(by_alias=True) for o in big.world.obstacles])
    tb = TK.takeover_tables(big, bw)  # type: ignore[arg-type]
    assert tb is not None
    path, cum = TK.plan_from(tb, 5.0, 0.0, 0, bw.kinds, bw.circles, bw.segments, bw.seg_range, here)
    assert path.shape == (0, 2) and cum.shape == (0,)


def test_the_first_goal_not_reached_and_the_stall_clock() -> None:
    sc = np.zeros(S.score_size(3))
    sc[S.N_SCORE : S.N_SCORE + 2] = [0.01, 4.0]  # squared distances: waypoint 0 passed, 1 not
    assert TK.first_goal(sc, 3, 0.25) == 1
    sc[S.N_SCORE + 1] = 0.04
    assert TK.first_goal(sc, 3, 0.25) == 2
    assert TK.first_goal(np.zeros(S.score_size(0)), 0, 0.25) == 0
    TK.restart_stall(sc, 12.5)
    assert sc[S.S_BEST] == math.inf and sc[S.S_BEST_T] == 12.5


def test_who_takes_over() -> None:
    s = load_scenario("closing-door")
    assert TK.takeover_after(s, decide(s)) == 10.0
    dwa = load_scenario("closing-door", ["controller.type=dwa"])
    assert TK.takeover_after(dwa, decide(dwa)) == 10.0
    for sets in (["planning.enabled=false"], ["planning.enabled=true"], ["planning.takeover=null"],
                 ["controller.type=dwa", "planning.enabled=true"]):  # fmt: skip
        t = load_scenario("closing-door", sets)
        assert TK.takeover_after(t, decide(t)) is None, sets
    u = load_scenario("u-trap")  # the line is blocked: the planner runs from the start
    assert TK.takeover_after(u, decide(u)) is None
    short = load_scenario("closing-door", ["sensing.mode=lidar", "sim.t_max=1"])
    lidar = run_batch(short, episodes=1, seed=1)
    assert lidar.planning["takeover"] == 10.0  # the stepped engine takes over as well


def test_the_stepped_engine_takes_over_as_the_kernel_does() -> None:
    """Ideal sensing through the stepped engine is the fused kernel bit for bit (tests/simulation/
    test_stepper.py), takeovers included: the same step, the same path, the same run after it."""
    # without the safety filter (the engines hand it different rows) and at 0.4 m/s, at which the law
    # alone keeps clear of the disc (at 0.7 m/s it runs into it at 19 s)
    s = load_scenario("closing-door", ["controller.safety.enabled=false", "actuator.max_speed=0.4"])
    a = run_batch(s, episodes=3, seed=5, log_episodes=(1,), engine="kernel")
    b = run_batch(s, episodes=3, seed=5, log_episodes=(1,), engine="stepper")
    assert [r.extras["takeovers"] for r in a.results] == [1, 1, 1]
    assert a.results == b.results
    np.testing.assert_array_equal(a.trajectories[1].positions, b.trajectories[1].positions)
    np.testing.assert_array_equal(a.trajectories[1].centroid_reference, b.trajectories[1].centroid_reference)


@pytest.mark.parametrize("value", ["0", "-3", "fast", "nan"])
def test_a_bad_takeover_time_is_refused_by_name(value: str) -> None:
    with pytest.raises(ScenarioError, match="takeover"):
        load_scenario("closing-door", [f"planning.takeover={value}"])
