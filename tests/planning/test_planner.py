"""Planned paths: collision-free in C-space (exact geometry), near the closed-form shortest, unreachable."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from omniform.planning.grid import GridFrame, cspace_from_occupancy, cspace_from_world, occupancy_from_points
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


def test_map_from_points_is_conservative() -> None:
    """From sampled obstacle points the C-space never admits a centre closer than rho to a point."""
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 6, (400, 2))
    frame = GridFrame.covering(np.array([-1.0, -1.0]), np.array([7.0, 7.0]), 0.1)
    cs = cspace_from_occupancy(frame, occupancy_from_points(frame, pts), 0.3)
    centres = frame.centres()[cs.free]
    d = np.hypot(centres[:, None, 0] - pts[None, :, 0], centres[:, None, 1] - pts[None, :, 1]).min(axis=1)
    assert d.min() > 0.3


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
    d = np.hypot(*(dense(second.points)[:, None, :] - seen[None, :, :]).transpose(2, 0, 1)).min()
    assert d >= 0.5
    # closing the gaps makes the goal unreachable
    planner.observe(np.c_[np.full(120, 5.0), np.linspace(-6.0, 6.0, 120)])
    assert planner.plan(start, goal) is None


def test_observed_map_plans_without_the_margin_where_it_leaves_no_path() -> None:
    """A wall across the way with a 1.6 m opening, reported as points: with an inflation of 0.7 m
    (footprint 0.45 + margin 0.25) the map stamped cell by cell leaves no room in it (the cells'
    half-diagonal counts too); the margin is a preference, so the planner goes through on the
    footprint's 0.45 m (the maze's first opening, 2.5 m for the DWA's 1.16 m, closed the same way on
    the lidar's map); with no opening, still no path."""
    from omniform.planning.planner import GlobalPlanner

    frame = GridFrame.covering(np.array([-2.0, -6.0]), np.array([12.0, 6.0]), 0.1)
    wall = np.concatenate([np.c_[np.full(80, 5.0), np.linspace(-6.0, -0.8, 80)],
                           np.c_[np.full(80, 5.0), np.linspace(0.8, 6.0, 80)]])  # fmt: skip
    start, goal = np.array([0.0, 0.0]), np.array([[10.0, 0.0]])
    strict = GlobalPlanner(frame, inflation=0.7)
    strict.observe(wall)
    assert strict.plan(start, goal) is None
    planner = GlobalPlanner(frame, inflation=0.7, fallback=0.45)
    planner.observe(wall)
    path = planner.plan(start, goal)
    assert path is not None and path.length == pytest.approx(10.0, abs=0.3)
    d = np.hypot(*(dense(path.points)[:, None, :] - wall[None, :, :]).transpose(2, 0, 1)).min()
    assert d >= 0.45
    # the path is judged against the inflation it was planned with: a point off it changes nothing
    planner.observe(np.array([[2.0, 4.0]]))
    assert not planner.needs_replan()
    planner.observe(np.c_[np.full(40, 5.0), np.linspace(-0.8, 0.8, 40)])
    assert planner.needs_replan() and planner.plan(start, goal) is None
    # with a world the map is exact: no fallback
    assert GlobalPlanner(frame, inflation=0.7, world=World.from_obstacles([]), fallback=0.45).fallback is None
