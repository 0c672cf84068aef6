"""Planned paths: collision-free in C-space (exact geometry), near the closed-form shortest, unreachable."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from omniform.planning.grid import (
    CSpace,
    GridFrame,
    add_points,
    clearance_at,
    cspace_from_points,
    cspace_from_world,
    new_extents,
)
from omniform.planning.planner import plan_path
from omniform.world.geometry import signed_distances
from omniform.world.world import World


def dense(points: np.ndarray, step: float = 0.01) -> np.ndarray:
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


WORLD = World.from_obstacles(
    [
        {"circle": {"center": [3.0, 0.5], "radius": 0.8}},
        {"polygon": [[5.5, -2.0], [6.5, -2.0], [6.5, 1.0], [5.5, 1.0]]},
        {"segment": {"from": [8.5, -1.0], "to": [8.5, 3.0]}},
    ]
)


@pytest.mark.parametrize(("algorithm", "smooth"), [("dijkstra", True), ("astar", True), ("dijkstra", False)])
def test_path_is_collision_free_in_cspace(algorithm: str, smooth: bool) -> None:
    rho = 0.6
    frame = GridFrame.covering(np.array([-2.0, -5.0]), np.array([12.0, 5.0]), 0.1)
    cs = cspace_from_world(WORLD, frame, rho)
    path = plan_path(cs, np.array([0.0, 0.0]), np.array([[11.0, 0.0]]), algorithm, smooth)
    assert path is not None
    sd = signed_distances(WORLD, dense(path.points)).min(axis=-1)
    assert sd.min() >= rho - 1e-9
    assert np.allclose(path.points[0], [0, 0]) and np.allclose(path.points[-1], [11, 0])


def test_length_close_to_the_closed_form_around_a_wall() -> None:
    """Around a wall x = 0, |y| <= 2 from (-3, 0) to (3, 0) with a disc of radius rho: the shortest path
    is two tangents to the rho-circle about a wall end plus the arc between them."""
    rho = 0.5
    world = World.from_obstacles([{"segment": {"from": [0.0, -2.0], "to": [0.0, 2.0]}}])
    frame = GridFrame.covering(np.array([-5.0, -5.0]), np.array([5.0, 5.0]), 0.05)
    cs = cspace_from_world(world, frame, rho)
    path = plan_path(cs, np.array([-3.0, 0.0]), np.array([[3.0, 0.0]]))
    assert path is not None
    d = math.hypot(3.0, 2.0)
    tangent = math.sqrt(d * d - rho * rho)
    # the tangent direction leaves the line to the wall end at asin(rho/d); the arc spans what is left
    half_turn = math.pi / 2 - math.atan2(2.0, 3.0) - math.asin(rho / d)
    expected = 2 * tangent + 2 * rho * half_turn
    # the grid keeps res/sqrt(2) more clearance, which costs a little length
    assert expected - 1e-6 <= path.length <= expected * 1.02
    assert signed_distances(world, dense(path.points)).min() >= rho


def test_through_waypoints_in_order() -> None:
    frame = GridFrame.covering(np.array([-1.0, -1.0]), np.array([3.0, 3.0]), 0.1)
    cs = cspace_from_world(World.from_obstacles([]), frame, 0.3)
    wps = np.array([[2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    path = plan_path(cs, np.array([0.0, 0.0]), wps)
    assert path is not None
    # each point is joined through its cell centre (at most res/sqrt(2) away, twice per point)
    assert 6.0 - 1e-9 <= path.length <= 6.0 + 4 * 2 * 0.1 / math.sqrt(2)
    for w in wps:
        assert np.hypot(*(path.points - w).T).min() < 1e-9


def test_enclosed_goal_is_unreachable() -> None:
    box = [
        {"segment": {"from": [4.0, -2.0], "to": [8.0, -2.0]}},
        {"segment": {"from": [8.0, -2.0], "to": [8.0, 2.0]}},
        {"segment": {"from": [8.0, 2.0], "to": [4.0, 2.0]}},
        {"segment": {"from": [4.0, 2.0], "to": [4.0, -2.0]}},
    ]
    frame = GridFrame.covering(np.array([-2.0, -5.0]), np.array([10.0, 5.0]), 0.1)
    cs = cspace_from_world(World.from_obstacles(box), frame, 0.5)
    assert plan_path(cs, np.array([0.0, 0.0]), np.array([[6.0, 0.0]])) is None
    # a gap narrower than the footprint is closed too, a wider one open
    for gap, ok in ((0.8, False), (1.4, True)):
        walls = [
            {"segment": {"from": [4.0, -5.0], "to": [4.0, -gap / 2]}},
            {"segment": {"from": [4.0, gap / 2], "to": [4.0, 5.0]}},
        ]
        frame2 = GridFrame.covering(np.array([-2.0, -5.0]), np.array([10.0, 5.0]), 0.05)
        cs2 = cspace_from_world(World.from_obstacles(walls), frame2, 0.5)
        assert (plan_path(cs2, np.array([0.0, 0.0]), np.array([[8.0, 0.0]])) is not None) == ok


def _least_distance(path: np.ndarray, pts: np.ndarray) -> float:
    """Least distance (m) from the polyline ``path`` (sampled every cm) to the points ``pts``."""
    return float(np.hypot(*(dense(path)[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)).min())


def _boxes(frame: GridFrame, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The occupied cells and their boxes of ``pts``."""
    occupied = np.zeros(frame.shape, dtype=bool)
    ext = new_extents(frame)
    assert add_points(frame, pts, occupied, ext)
    assert not add_points(frame, pts, occupied, ext)  # the same points again change nothing
    return occupied, ext


def _points_map(frame: GridFrame, pts: np.ndarray, rho: float) -> CSpace:
    return cspace_from_points(frame, *_boxes(frame, pts), rho)


def test_map_of_point_boxes_is_conservative_and_exact_where_it_decides() -> None:
    """Cells with the box of their points: a free centre is never closer than rho to a point; a
    centre is free exactly when its distance to the nearest box (computed here by brute force over
    every box, from the points themselves) exceeds rho + res/√2; near that limit the clearance is
    that distance, elsewhere a lower bound; at any point of the grid the same."""
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 6, (400, 2))
    frame = GridFrame.covering(np.array([-1.0, -1.0]), np.array([7.0, 7.0]), 0.1)
    rho = 0.3
    limit = rho + frame.resolution / math.sqrt(2.0)
    cs = _points_map(frame, pts, rho)
    centres = frame.centres().reshape(-1, 2)
    d = np.hypot(centres[:, None, 0] - pts[None, :, 0], centres[:, None, 1] - pts[None, :, 1]).min(axis=1)
    assert d[cs.free.reshape(-1)].min() > rho
    cell = np.floor((pts - [frame.x0, frame.y0]) / frame.resolution).astype(int)
    boxes = []
    for c in {tuple(x) for x in cell}:
        inside = pts[(cell == c).all(axis=1)]
        boxes.append(np.r_[inside.min(axis=0), inside.max(axis=0)])
    b = np.array(boxes)

    def to_boxes(q: np.ndarray) -> np.ndarray:
        dx = np.maximum(np.maximum(b[None, :, 0] - q[:, None, 0], q[:, None, 0] - b[None, :, 2]), 0.0)
        dy = np.maximum(np.maximum(b[None, :, 1] - q[:, None, 1], q[:, None, 1] - b[None, :, 3]), 0.0)
        return np.hypot(dx, dy).min(axis=1)

    exact = to_boxes(centres)
    clear = cs.clearance.reshape(-1)
    np.testing.assert_array_equal(cs.free.reshape(-1), exact > limit)
    assert np.all(clear <= exact + 1e-12)
    near = np.abs(exact - limit) < 0.02
    assert near.sum() > 100
    np.testing.assert_allclose(clear[near], exact[near], rtol=0, atol=1e-12)
    q = rng.uniform(-1.0, 7.0, (3000, 2))
    at = clearance_at(frame, *_boxes(frame, pts), q, limit)
    ex = to_boxes(q)
    upto = ex <= limit
    np.testing.assert_allclose(at[upto], ex[upto], rtol=0, atol=1e-12)
    assert np.all(at[~upto] > limit) and np.all(at <= ex + 1e-12)


def test_map_of_point_boxes_keeps_an_opening_the_cell_stamps_close() -> None:
    """The doorway's wall (2 m opening, y = -0.7 .. 1.3) seen as lidar points, for the DWA's
    footprint of 0.86 m, with the points' noise (1 % of the range put points 1–8 cm past the wall's
    ends in the runs; here 7 and 1 cm): on the true map the opening leaves room (1.0 − 0.86 − res/√2
    = 0.07 m); on the cells stamped whole that the planner used before, with the half-diagonal
    counted twice, it was closed (a path 17.6 m long, around a wall's end), and the formation went
    around one of the wall's 6 m ends (half the episodes stalled on the way); the
    boxes of the points keep it, and the path goes through with the footprint's clearance from
    every point."""
    world = World.from_obstacles(
        [
            {"segment": {"from": [5.0, -6.0], "to": [5.0, -0.7]}},
            {"segment": {"from": [5.0, 1.3], "to": [5.0, 6.0]}},
        ]
    )
    rng = np.random.default_rng(2)
    ys = np.r_[rng.uniform(-6.0, -0.7, 300), -0.63, rng.uniform(1.3, 6.0, 300), 1.29]
    pts = np.c_[np.full(len(ys), 5.0), ys]
    frame = GridFrame.covering(np.array([-2.0, -8.0]), np.array([12.0, 8.0]), 0.1)
    rho = 0.8557
    start, goal = np.array([0.0, 0.0]), np.array([[10.0, 0.0]])
    truth = plan_path(cspace_from_world(world, frame, rho), start, goal)
    boxed = plan_path(_points_map(frame, pts, rho), start, goal)
    assert truth is not None and truth.length < 10.5
    assert boxed is not None and boxed.length < 10.5
    d = _least_distance(boxed.points, pts)
    assert d >= rho


def test_observed_map_replans_when_a_new_obstacle_blocks_the_path() -> None:
    """Lidar mode: the map starts empty; reported points of a wall across the path force a detour."""
    from omniform.planning.planner import GlobalPlanner

    frame = GridFrame.covering(np.array([-2.0, -6.0]), np.array([12.0, 6.0]), 0.1)
    planner = GlobalPlanner(frame, inflation=0.5)
    start, goal = np.array([0.0, 0.0]), np.array([[10.0, 0.0]])
    first = planner.plan(start, goal)
    assert first is not None and first.length == pytest.approx(10.0, abs=0.3)
    assert not planner.needs_replan()
    # points off the path: the map changes, the plan stays valid
    assert planner.observe(np.array([[5.0, 4.5], [5.1, 4.5]]))
    assert not planner.needs_replan()
    wall = np.c_[np.full(60, 5.0), np.linspace(-3.0, 3.0, 60)]
    assert planner.observe(wall)
    assert planner.needs_replan()
    second = planner.plan(start, goal)
    assert second is not None and second.length > 10.5
    seen = np.concatenate([wall, [[5.0, 4.5], [5.1, 4.5]]])
    d = _least_distance(second.points, seen)
    assert d >= 0.5
    # closing the gaps makes the goal unreachable
    planner.observe(np.c_[np.full(120, 5.0), np.linspace(-6.0, 6.0, 120)])
    assert planner.plan(start, goal) is None


def _wall_with_opening(half: float) -> np.ndarray:
    """(160, 2) points of the wall x = 5 from y = −6 to 6 with an opening |y| < ``half``."""
    ys = np.r_[np.linspace(-6.0, -half, 80), np.linspace(half, 6.0, 80)]
    return np.c_[np.full(160, 5.0), ys]


def _through_wall(half: float, inflation: float, fallback: float | None = None) -> tuple[Any, Any]:
    """A planner (its inflation and fallback) that has seen :func:`_wall_with_opening`'s wall, and
    its plan from (0, 0) to (10, 0) across it (None: no path)."""
    from omniform.planning.planner import GlobalPlanner

    frame = GridFrame.covering(np.array([-2.0, -6.0]), np.array([12.0, 6.0]), 0.1)
    planner = GlobalPlanner(frame, inflation=inflation, fallback=fallback)
    planner.observe(_wall_with_opening(half))
    return planner, planner.plan(np.array([0.0, 0.0]), np.array([[10.0, 0.0]]))


def test_observed_map_plans_without_the_margin_where_it_leaves_no_path() -> None:
    """A wall across the way with a 1.6 m opening, reported as points: with an inflation of 0.7 m
    (footprint 0.45 + margin 0.25) the map leaves no room in it (the cells' half-diagonal counts
    too: 0.8 − 0.05 < 0.7 + 0.07); the margin is a preference, so the planner goes through on the
    footprint's 0.45 m (the maze's first opening, 2.5 m for the DWA's 1.16 m, closed the same way on
    the lidar's map); with no opening, still no path."""
    from omniform.planning.planner import GlobalPlanner

    assert _through_wall(0.8, 0.7)[1] is None
    planner, path = _through_wall(0.8, 0.7, 0.45)
    wall = _wall_with_opening(0.8)
    assert path is not None and path.length == pytest.approx(10.0, abs=0.3)
    d = _least_distance(path.points, wall)
    assert d >= 0.45
    # the path is judged against the inflation it was planned with: a point off it changes nothing
    planner.observe(np.array([[2.0, 4.0]]))
    assert not planner.needs_replan()
    planner.observe(np.c_[np.full(40, 5.0), np.linspace(-0.8, 0.8, 40)])
    assert planner.needs_replan() and planner.plan(np.array([0.0, 0.0]), np.array([[10.0, 0.0]])) is None
    # with a world the map is exact: no fallback
    exact = GlobalPlanner(planner.frame, inflation=0.7, world=World.from_obstacles([]), fallback=0.45)
    assert exact.fallbacks == ()


def test_observed_map_plans_at_the_cells_centres_before_it_gives_up() -> None:
    """A 1.12 m opening for a 0.45 m footprint, as points: the true opening leaves 0.11 m, but no
    cell centre in it is farther than 0.45 + res/√2 from the wall's ends (the half-diagonal that
    makes every segment between free centres safe), so the footprint alone finds no path; the last
    try keeps the footprint at the cells' centres only, and goes through with at least
    0.45 − res/√2 everywhere (0.51 m at the wall, measured from the points)."""
    assert _through_wall(0.56, 0.45)[1] is None
    planner, path = _through_wall(0.56, 0.45, 0.45)
    wall = _wall_with_opening(0.56)
    assert planner.fallbacks == (pytest.approx(0.45 - 0.1 / math.sqrt(2.0)),)
    assert path is not None and path.length == pytest.approx(10.0, abs=0.3)
    assert planner.planned_with == pytest.approx(0.45 - 0.1 / math.sqrt(2.0))
    d = _least_distance(path.points, wall)
    assert d >= 0.45 - 0.1 / math.sqrt(2.0)
    assert not planner.needs_replan()


def test_observed_map_judges_the_path_at_its_own_points() -> None:
    """A new point 2 cm beyond the inflation from a diagonal path leaves the plan valid, though the
    centre of a cell the path crosses lies inside it (judged at the cells' centres, such points
    turned a formation in the dense field back from a gap it was in, and it stalled); 2 cm inside
    the inflation it is a re-plan."""
    from omniform.planning.planner import GlobalPlanner

    frame = GridFrame.covering(np.array([-2.0, -6.0]), np.array([12.0, 6.0]), 0.1)
    planner = GlobalPlanner(frame, inflation=0.5)
    path = planner.plan(np.array([0.0, 0.0]), np.array([[10.0, 1.0]]))
    assert path is not None
    a, b = path.points[1], path.points[-2]  # the shortcut between the end cells' centres
    t = (b - a) / np.hypot(*(b - a))
    normal = np.array([-t[1], t[0]])
    sample_cells = {frame.cell_of(q) for q in dense(path.points, 0.05)}
    centres = np.array([frame.centre(c) for c in sample_cells])

    def nearest_centre(gap: float, f: float) -> float:
        return float(np.hypot(*(centres - (a + f * (b - a) + gap * normal)).T).min())

    # where along the path a cell it crosses has its centre farthest toward the new point
    foot = a + min(np.linspace(0.3, 0.7, 81), key=lambda f: nearest_centre(0.52, f)) * (b - a)
    for gap, replan in ((0.52, False), (0.48, True)):
        q = foot + gap * normal
        d = np.hypot(*(dense(path.points, 0.001) - q).T).min()
        assert d == pytest.approx(gap, abs=1e-3)
        assert min(np.hypot(*(frame.centre(c) - q)) for c in sample_cells) < 0.5
        assert planner.observe(q[None])
        assert planner.needs_replan() == replan
