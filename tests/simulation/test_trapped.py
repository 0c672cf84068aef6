"""The ``trapped`` failure: a formation split around an obstacle that makes no progress (issue 18)."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control import params as P  # noqa: N812
from omniform.core.types import ST_STALLED, ST_TIMEOUT, ST_TRAPPED, STATUS_NAMES
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.compile import compile_scenario
from omniform.simulation.near import observe_world
from omniform.simulation.trap import TRAP_STILL, split_around_obstacle
from omniform.world.geometry import segment_obstacle_distance

from .conftest import SQUARE, make


def _world(obstacles):  # type: ignore[no-untyped-def]
    """The square formation away from the obstacles (only the world and the parameters are used)."""
    far = [[10, 10], [10, 11], [11, 10], [11, 11]]
    # the goal far from the obstacles too (the config checks refuse a goal that cannot be reached)
    goal = {"position": [20, 20]}
    d = {**SQUARE, "robots": {"start": far}, "goal": goal, "world": {"obstacles": obstacles}}
    c = compile_scenario(make(d))
    return c, c.world


def _split(positions, obstacles):  # type: ignore[no-untyped-def]
    c, w = _world(obstacles)
    p = np.ascontiguousarray(positions, dtype=float)
    cp = np.zeros((len(p), w.n_obstacles, 3))
    pair = np.zeros((len(p), len(p)))
    off = np.zeros((w.n_obstacles, 2))
    observe_world(p, w.kinds, w.circles, w.segments, w.seg_range, off, cp, pair)
    return split_around_obstacle(p, cp, w.kinds, w.circles, w.segments, w.seg_range, off, c.params)


def test_segment_obstacle_distance_by_hand() -> None:
    square = {"polygon": [[3, -1], [4, -1], [4, 1], [3, 1]]}
    _, w = _world([{"circle": {"center": [0, 0], "radius": 1}}, square])
    seg = (w.kinds, w.circles, w.segments, w.seg_range)

    def gap(a, b, k):  # type: ignore[no-untyped-def]
        r = seg[3][k]
        return segment_obstacle_distance(*a, *b, seg[0][k], seg[1][k], seg[2], r[0], r[1], 0.0, 0.0)

    assert gap((-2, 1.5), (2, 1.5), 0) == pytest.approx(0.5)  # centre 1.5 from the line, radius 1
    assert gap((-2, 0.5), (2, 0.5), 0) == 0.0  # through the circle
    assert gap((-3, 3), (-2, 3), 0) == pytest.approx(np.hypot(2, 3) - 1)  # the nearer end counts
    assert gap((2, 0), (5, 0), 1) == 0.0  # across the square
    assert gap((2, 2), (5, 2), 1) == pytest.approx(1.0)  # 1 m above its top edge
    assert gap((2.5, -3), (2.5, 3), 1) == pytest.approx(0.5)  # beside its left edge


def test_split_needs_one_robot_on_each_side_near_the_obstacle() -> None:
    disc = [{"circle": {"center": [0, 0], "radius": 0.75}}]
    # the thesis' trap: a 2 m edge with both ends at R_safe (0.5 m) from a 0.75 m circle is tangent
    # to the circle itself (sqrt(1.25² − 1²) = 0.75), so the test asks for the safe disc
    y = -np.sqrt(1.25**2 - 1.0)
    assert _split([[1.0, y], [1.0, y + 3], [-1.0, y], [-1.0, y + 3]], disc) == 0
    # two robots near the circle but both on its right, 1 m apart: not a split
    assert _split([[1.3, -0.5], [1.3, 0.5], [3.3, -0.5], [3.3, 0.5]], disc) == -1
    # robots either side but far out (3.75 m from the boundary): the obstacle does not hold them
    assert _split([[4.5, 0], [4.5, 3], [-4.5, 0], [-4.5, 3]], disc) == -1
    wall = {"segment": {"from": [0, -2], "to": [0, 3]}}
    # a wall between two robots is a split around it; two robots side by side along it are not
    assert _split([[-0.4, 0.0], [-0.4, 1.0], [0.4, 0.0], [0.4, 1.0]], [wall]) == 0
    assert _split([[0.2, 0.0], [0.2, 1.0], [1.2, 0.0], [1.2, 1.0]], [wall]) == -1
    # inside a U of three walls: the side walls push the robots toward each other, not apart
    u = [{"segment": {"from": [-1, -1], "to": [-1, 2]}}, {"segment": {"from": [1, -1], "to": [1, 2]}},
         {"segment": {"from": [-1, -1], "to": [1, -1]}}]
    assert _split([[-0.6, 0.0], [-0.6, 1.0], [0.6, 0.0], [0.6, 1.0]], u) == -1


def _finished(status: int, still_s: float, split_share: float, stall_time: float = np.inf) -> str | None:
    """The failure of an episode that ended at 100 s with the given still time and split share."""
    prm = np.zeros(P.N_PARAMS)
    prm[P.STALL_TIME] = stall_time
    prm[P.SETTLE] = 1.0
    sc = np.zeros(S.score_size(0))
    S.score_init(sc)
    sc[S.M_STATUS] = status
    sc[S.M_END_TIME] = 100.0
    sc[S.S_BEST_T] = 100.0 - still_s
    sc[S.S_STILL_N] = 1000.0
    sc[S.S_SPLIT_N] = 1000.0 * split_share
    S.score_finish(sc, np.zeros((4, 2)), prm)
    return STATUS_NAMES[int(sc[S.M_STATUS])]


def test_score_finish_names_a_trap_only_when_still_and_split() -> None:
    running = S.ST_RUNNING
    assert _finished(running, 80.0, 0.9) == "trapped"
    assert _finished(running, 80.0, 0.3) == "timeout"  # still, but not split around an obstacle
    assert _finished(running, TRAP_STILL - 1.0, 1.0) == "timeout"  # moved a moment ago
    assert _finished(ST_STALLED, 31.0, 0.8, stall_time=30.0) == "trapped"
    assert _finished(ST_STALLED, 11.0, 0.8, stall_time=10.0) == "trapped"  # the stall stop came first
    assert _finished(ST_STALLED, 31.0, 0.1, stall_time=30.0) == "stalled"
    assert ST_TIMEOUT != ST_TRAPPED and STATUS_NAMES[ST_TRAPPED] == "trapped"


def test_thesis_law_trapped_in_every_engine() -> None:
    """Seed 500 of the thesis example (SD 1 m): at 1 ms steps the front edge ends either side of the
    circle at (4, 7) and never leaves; at 10 ms steps, where the trap is a limit cycle, the formation
    gets past it and is caught by the circle at (1, 4). The kernel and the stepped engine agree."""
    from omniform.simulation.engine import run_batch

    for dt, log_every, where in ((0.001, 100, [4.0, 9.2]), (0.01, 10, [1.2, 6.5])):
        s = load_scenario(
            "thesis-numerical",
            ["robots.start_noise_sd=1", "controller.variant=thesis", "sim.t_max=60", f"sim.dt={dt}",
             f"sim.log_every={log_every}"],
        )
        r = run_batch(s, episodes=1, seed=500, log_episodes=(), engine="kernel").results[0]
        assert r.failure == "trapped", (dt, r.failure)
        assert r.failure_position == pytest.approx(where, abs=0.5)
        if dt == 0.01:
            assert run_batch(s, episodes=1, seed=500, log_episodes=(), engine="stepper").results[0] == r
