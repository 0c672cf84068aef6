"""Robot-scans per second of the simulated lidar (the numba kernel against a plain numpy baseline)
and of perception of those scans (the compiled FastPerception against the numpy reference
BatchPerception of tests/perception/reference).

Setup: 360 beams, 4 robots in a 0.8 m square (shrouds occlude each other), 10 obstacles (6 circles,
2 square polygons, 2 walls), B = 1000 episodes with jittered formation positions and headings,
default noise and dropouts. Run: ``.venv/bin/python benchmarks/bench_lidar.py [--episodes B]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from omniform.perception import FastPerception, LidarConfig, ObstacleParams, beam_angles
from omniform.simulation.sensors.lidar import episode_seeds, scan
from omniform.world.geometry import KIND_CIRCLE
from omniform.world.world import World

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root: the reference

from tests.perception.reference import BatchPerception


def make_world() -> World:
    obstacles: list[dict] = [
        {"circle": {"center": [2.5, 1.0], "radius": 0.5}},
        {"circle": {"center": [-2.0, 2.5], "radius": 0.3}},
        {"circle": {"center": [4.0, -2.0], "radius": 0.75}},
        {"circle": {"center": [-3.5, -1.5], "radius": 0.4}},
        {"circle": {"center": [1.0, -3.0], "radius": 0.6}},
        {"circle": {"center": [6.0, 3.0], "radius": 0.3}},
        {"polygon": [[-1.0, 4.0], [0.0, 4.0], [0.0, 5.0], [-1.0, 5.0]]},
        {"polygon": [[3.0, 3.5], [4.0, 3.5], [4.0, 4.5], [3.0, 4.5]]},
        {"segment": {"from": [-6.0, -5.0], "to": [8.0, -5.0]}},
        {"segment": {"from": [-6.0, -5.0], "to": [-6.0, 7.0]}},
    ]
    return World.from_obstacles(obstacles)


def make_states(episodes: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    square = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])
    centre = rng.uniform(-1.0, 1.0, size=(episodes, 1, 2))
    positions = centre + square[None] + rng.normal(0.0, 0.05, size=(episodes, 4, 2))
    headings = rng.uniform(-np.pi, np.pi, size=(episodes, 4))
    return positions, headings


def scan_numpy(world: World, positions: np.ndarray, headings: np.ndarray, cfg: LidarConfig,
               rng: np.random.Generator) -> np.ndarray:
    """Baseline: every beam against every primitive, broadcast with numpy (B, N, beams, primitives)."""
    B, N = positions.shape[:2]
    ang = beam_angles(cfg, body_frame=True)[None, None, :] + headings[..., None]  # world-frame angles
    ux = np.cos(ang)[..., None]
    uy = np.sin(ang)[..., None]
    c, s = np.cos(headings), np.sin(headings)
    mx, my = cfg.mount_offset
    ox = (positions[..., 0] + c * mx - s * my)[..., None, None]
    oy = (positions[..., 1] + s * mx + c * my)[..., None, None]
    best = np.full((B, N, cfg.beams), np.inf)

    # circles: world circles and the other robots' shrouds
    circ = world.circles[world.kinds == KIND_CIRCLE]
    cx = np.broadcast_to(circ[:, 0], (B, N, len(circ)))
    cy = np.broadcast_to(circ[:, 1], (B, N, len(circ)))
    cr = np.broadcast_to(circ[:, 2], (B, N, len(circ)))
    shroud_x = np.broadcast_to(positions[:, None, :, 0], (B, N, N))
    shroud_y = np.broadcast_to(positions[:, None, :, 1], (B, N, N))
    own = np.broadcast_to(np.eye(N, dtype=bool), (B, N, N))
    sr = np.where(own, np.nan, cfg.shroud_radius)
    cx = np.concatenate([cx, shroud_x], axis=2)[:, :, None, :]
    cy = np.concatenate([cy, shroud_y], axis=2)[:, :, None, :]
    cr = np.concatenate([cr, sr], axis=2)[:, :, None, :]
    vx = cx - ox
    vy = cy - oy
    b = ux * vx + uy * vy
    disc = b * b - (vx * vx + vy * vy - cr * cr)
    with np.errstate(invalid="ignore"):
        sq = np.sqrt(disc)
        t = np.where(b - sq >= 0.0, b - sq, b + sq)
        t = np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
    best = np.minimum(best, np.nanmin(np.where(np.isnan(t), np.inf, t), axis=3))

    # segments
    segs = world.segments
    ax = segs[:, 0] - ox
    ay = segs[:, 1] - oy
    ex = segs[:, 2] - segs[:, 0]
    ey = segs[:, 3] - segs[:, 1]
    den = ux * ey - uy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (ax * ey - ay * ex) / den
        ss = (ax * uy - ay * ux) / den
    ts = np.where((den != 0.0) & (ts >= 0.0) & (ss >= 0.0) & (ss <= 1.0), ts, np.inf)
    best = np.minimum(best, ts.min(axis=3))

    best[best > cfg.max_range] = np.inf
    noisy = best * (1.0 + cfg.noise_sd_rel * rng.standard_normal(best.shape))
    noisy[rng.random(best.shape) < cfg.dropout] = np.inf
    noisy[(noisy < cfg.min_range) | (noisy > cfg.max_range)] = np.inf
    return noisy


def timed(fn: Callable[[], object], repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    world = make_world()
    cfg = LidarConfig()
    positions, headings = make_states(args.episodes, rng)
    seeds = episode_seeds(rng, args.episodes)
    out = np.empty((args.episodes, 4, cfg.beams))
    robot_scans = args.episodes * 4

    def run_numba() -> None:
        scan(world.kinds, world.circles, world.segments, world.seg_range, positions, headings,
             cfg=cfg, seeds=seeds, step=1, out=out)

    run_numba()  # compile / load the cache
    t_numba = timed(run_numba, args.repeats)

    # check the two implementations agree without noise
    quiet = cfg.noiseless()
    a = scan(world.kinds, world.circles, world.segments, world.seg_range, positions[:50], headings[:50],
             cfg=quiet)
    b = scan_numpy(world, positions[:50], headings[:50], quiet, rng)
    agree = np.allclose(a, b, atol=1e-9, equal_nan=False)

    t_numpy = timed(lambda: scan_numpy(world, positions, headings, cfg, rng), max(1, args.repeats // 3))

    print(f"machine: {platform.platform()} | {platform.processor() or platform.machine()} | "
          f"python {platform.python_version()} | os.cpu_count() = {os.cpu_count()}")
    print(f"setup: B={args.episodes} episodes x 4 robots, {cfg.beams} beams, {world.n_obstacles} obstacles "
          f"({len(world.segments)} segments), noise {cfg.noise_sd_rel:.0%} of range, dropout {cfg.dropout}")
    for name, t in (("numba kernel  ", t_numba), ("numpy baseline", t_numpy)):
        print(f"{name}: {t * 1e3:8.2f} ms per batch  -> {robot_scans / t:12,.0f} robot-scans/s")
    print(f"speed-up numba / numpy: {t_numpy / t_numba:.1f}x   (noiseless results agree: {agree})")
    print(f"target >= 200,000 robot-scans/s: {'met' if robot_scans / t_numba >= 2e5 else 'NOT met'}")

    # perception of the same scans: every robot tracks the 3 others, obstacles nearest first
    square = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])
    others = [[j for j in range(4) if j != i] for i in range(4)]
    for label, params in (("fit every cluster", ObstacleParams()),
                          ("fit_range 2 m (scenario default)", ObstacleParams(fit_range=2.0))):
        fast = FastPerception(args.episodes, others, square, cfg, headings=headings, obstacle_params=params)
        fast.update(out)  # compile / load the cache
        t_fast = timed(lambda fast=fast: fast.update(out), args.repeats)  # type: ignore[misc]
        few = 25
        ref = BatchPerception(few, others, square, cfg, headings=headings[:few], obstacle_params=params)
        t_ref = timed(lambda ref=ref, few=few: ref.update(out[:few]), 1) * args.episodes / few  # type: ignore[misc]
        print(f"perception, {label}:")
        for name, t in (("  compiled FastPerception", t_fast), ("  numpy BatchPerception  ", t_ref)):
            print(f"{name}: {t * 1e3:9.2f} ms per batch  -> {robot_scans / t:12,.0f} robot-scans/s")
        print(f"  speed-up compiled / numpy: {t_ref / t_fast:.0f}x")


if __name__ == "__main__":
    main()
