"""The simulated lidar against closed-form ray intersections, occlusion, noise and seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.simulation.sensors.lidar import scan, scan_world
from omniform.world.world import World

QUIET = LidarConfig(noise_sd_rel=0.0, dropout=0.0)
coord = st.floats(-5.0, 5.0, allow_nan=False)


def expected_circle(o: np.ndarray, angles: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Nearest t >= 0 with |o + t u − c| = r, solved as a quadratic per beam (inf if none)."""
    out = np.full(angles.shape, np.inf)
    for j, a in enumerate(angles):
        u = np.array([math.cos(a), math.sin(a)])
        w = o - c
        bq = 2.0 * u @ w
        cq = w @ w - r * r
        disc = bq * bq - 4.0 * cq
        if disc < 0.0:
            continue
        roots = sorted([(-bq - math.sqrt(disc)) / 2.0, (-bq + math.sqrt(disc)) / 2.0])
        ts = [t for t in roots if t >= 0.0]
        if ts:
            out[j] = ts[0]
    return out


def expected_segment(o: np.ndarray, angles: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve o + t u = a + s (b − a) for (t, s) per beam with a 2×2 linear system."""
    out = np.full(angles.shape, np.inf)
    for j, ang in enumerate(angles):
        u = np.array([math.cos(ang), math.sin(ang)])
        m = np.column_stack([u, a - b])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        t, s = np.linalg.solve(m, a - o)
        if t >= 0.0 and 0.0 <= s <= 1.0:
            out[j] = t
    return out


def apply_limits(t: np.ndarray, cfg: LidarConfig) -> np.ndarray:
    return np.where((t >= cfg.min_range) & (t <= cfg.max_range), t, np.inf)


def assert_ranges_match(got: np.ndarray, want: np.ndarray) -> None:
    # a beam grazing a boundary may flip between hit and miss: allow a few such beams
    both = np.isfinite(got) & np.isfinite(want)
    assert np.allclose(got[both], want[both], atol=1e-7)
    assert int(np.sum(np.isfinite(got) != np.isfinite(want))) <= 2


def test_beam_convention_matches_laserscan() -> None:
    cfg = LidarConfig()
    a = beam_angles(cfg)
    assert cfg.first_angle == pytest.approx(-math.pi)
    assert cfg.angle_increment == pytest.approx(math.radians(1.0))
    assert a[0] == pytest.approx(-math.pi) and a[180] == pytest.approx(0.0)
    assert a[270] == pytest.approx(math.pi / 2)


@settings(max_examples=40, deadline=None)
@given(cx=coord, cy=coord, r=st.floats(0.05, 2.0), px=coord, py=coord, yaw=st.floats(-math.pi, math.pi))
def test_ray_circle_closed_form(cx: float, cy: float, r: float, px: float, py: float, yaw: float) -> None:
    # a lidar exactly on the surface is degenerate (the near root is ±0 by rounding) and cannot
    # happen on a robot, whose body keeps the lidar off every obstacle
    assume(abs(math.hypot(px - cx, py - cy) - r) > 1e-6)
    world = World.from_obstacles([{"circle": {"center": [cx, cy], "radius": r}}])
    got = scan_world(world, np.array([[[px, py]]]), np.array([[yaw]]), cfg=QUIET)[0, 0]
    o = np.array([px, py])
    want = apply_limits(expected_circle(o, beam_angles(QUIET) + yaw, np.array([cx, cy]), r), QUIET)
    assert_ranges_match(got, want)


@settings(max_examples=40, deadline=None)
@given(ax=coord, ay=coord, bx=coord, by=coord, px=coord, py=coord, yaw=st.floats(-math.pi, math.pi))
def test_ray_segment_closed_form(ax: float, ay: float, bx: float, by: float, px: float, py: float,
                                 yaw: float) -> None:
    world = World.from_obstacles([{"segment": {"from": [ax, ay], "to": [bx, by]}}])
    got = scan_world(world, np.array([[[px, py]]]), np.array([[yaw]]), cfg=QUIET)[0, 0]
    o = np.array([px, py])
    want = apply_limits(expected_segment(o, beam_angles(QUIET) + yaw, np.array([ax, ay]), np.array([bx, by])),
                        QUIET)
    assert_ranges_match(got, want)


def test_polygon_is_hit_on_its_near_edges() -> None:
    square = [[1.0, -0.5], [2.0, -0.5], [2.0, 0.5], [1.0, 0.5]]
    for poly in (square, square[::-1]):  # both orientations
        world = World.from_obstacles([{"polygon": poly}])
        got = scan_world(world, np.zeros((1, 1, 2)), cfg=QUIET)[0, 0]
        v = np.array(poly)
        edges = [expected_segment(np.zeros(2), beam_angles(QUIET), v[k], v[(k + 1) % 4]) for k in range(4)]
        want = np.min(edges, axis=0)
        assert_ranges_match(got, apply_limits(want, QUIET))
        assert got[180] == pytest.approx(1.0)


def test_mount_offset_and_heading() -> None:
    world = World.from_obstacles([{"segment": {"from": [3.0, -5.0], "to": [3.0, 5.0]}}])
    cfg = LidarConfig(noise_sd_rel=0.0, dropout=0.0, mount_offset=(0.2, 0.0))
    # heading +90°: the body's +x is the world's +y, so the wall at x = 3 is on the body's right
    got = scan_world(world, np.zeros((1, 1, 2)), np.array([[math.pi / 2]]), cfg=cfg)[0, 0]
    # lidar sits at world (0, 0.2); beam −90° (index 90) points along world +x
    assert got[90] == pytest.approx(3.0)
    got0 = scan_world(world, np.zeros((1, 1, 2)), cfg=cfg)[0, 0]
    assert got0[180] == pytest.approx(2.8)


def test_robots_occlude_each_other_but_not_themselves() -> None:
    world = World.from_obstacles([{"segment": {"from": [5.0, -5.0], "to": [5.0, 5.0]}}])
    pos = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]])
    got = scan_world(world, pos, cfg=QUIET)[0]
    assert got[0, 180] == pytest.approx(0.9)  # robot 1's shroud, robot 2 and the wall hidden
    assert got[1, 180] == pytest.approx(0.9) and got[1, 0] == pytest.approx(0.9)  # sees 0 and 2
    assert got[2, 180] == pytest.approx(3.0)  # the wall; its own shroud is invisible
    assert np.all(got >= QUIET.min_range)


def test_range_limits_give_inf() -> None:
    world = World.from_obstacles([{"circle": {"center": [0.1, 0.0], "radius": 0.02}},
                                  {"segment": {"from": [-20.0, -20.0], "to": [-20.0, 20.0]}}])
    got = scan_world(world, np.zeros((1, 1, 2)), cfg=QUIET)[0, 0]
    assert np.isinf(got[180])  # 0.08 m < min_range
    assert np.isinf(got[0])  # the wall at 20 m > max_range
    assert np.all(np.isinf(got))


def test_moving_obstacle_offsets() -> None:
    world = World.from_obstacles([{"circle": {"center": [2.0, 0.0], "radius": 0.5},
                                   "motion": {"velocity": [1.0, 0.0]}}])
    assert scan_world(world, np.zeros((1, 1, 2)), time=0.0, cfg=QUIET)[0, 0, 180] == pytest.approx(1.5)
    assert scan_world(world, np.zeros((1, 1, 2)), time=1.0, cfg=QUIET)[0, 0, 180] == pytest.approx(2.5)
    per_episode = np.array([[[0.0, 0.0]], [[1.0, 0.0]]])
    got = scan(world.kinds, world.circles, world.segments, world.seg_range, np.zeros((2, 1, 2)),
               offsets=per_episode, cfg=QUIET)
    assert got[0, 0, 180] == pytest.approx(1.5) and got[1, 0, 180] == pytest.approx(2.5)


def test_noise_dropout_statistics_and_seeding() -> None:
    world = World.from_obstacles([{"circle": {"center": [0.0, 0.0], "radius": 4.0}}])  # around the robot
    cfg = LidarConfig()
    pos = np.zeros((200, 1, 2))
    seeds = np.arange(200)
    a = scan_world(world, pos, cfg=cfg, seeds=seeds, step=3)
    b = scan_world(world, pos, cfg=cfg, seeds=seeds, step=3)
    c = scan_world(world, pos, cfg=cfg, seeds=seeds, step=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # episode 7 alone gives the same scan as inside the batch
    np.testing.assert_array_equal(scan_world(world, pos[:1], cfg=cfg, seeds=seeds[7:8], step=3)[0], a[7])
    drop = np.isinf(a).mean()
    assert 0.007 < drop < 0.013
    fin = a[np.isfinite(a)]
    assert abs(fin.mean() - 4.0) < 0.002
    assert fin.std() == pytest.approx(0.04, rel=0.05)
    r1 = scan_world(world, pos[:3], cfg=cfg, rng=np.random.default_rng(5))
    r2 = scan_world(world, pos[:3], cfg=cfg, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(r1, r2)


def test_bad_inputs_raise() -> None:
    world = World.from_obstacles([])
    with pytest.raises(ValueError, match="positions"):
        scan_world(world, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="min_range"):
        LidarConfig(min_range=13.0)
    assert np.all(np.isinf(scan_world(world, np.zeros((1, 1, 2)), cfg=QUIET)))


def test_one_build_for_every_batch_size() -> None:
    """A batch of one and a batch of three (headings and offsets given as the engine gives them)
    run the same compiled ray caster: a warm-up of one episode leaves nothing to compile for a run of
    several (a read-only broadcast view made another signature, 11 s of compiling at a user's first
    run)."""
    from omniform.simulation.sensors.lidar import _scan_kernel

    world = World.from_obstacles([{"circle": {"center": [2.0, 0.0], "radius": 0.5},
                                   "motion": {"velocity": [1.0, 0.0]}}])
    for b in (1, 3):
        pos = np.zeros((b, 2, 2))
        pos[:, 1, 0] = -1.0
        scan(world.kinds, world.circles, world.segments, world.seg_range, pos, headings=np.zeros((b, 2)),
             offsets=np.zeros((1, 2)), cfg=QUIET)
        if b == 1:
            signatures = list(_scan_kernel.signatures)
    assert list(_scan_kernel.signatures) == signatures
