"""Real-time factor of the MuJoCo backend: 4 Nexus robots with lidar at 5.5 Hz, against the 2D engine.

Scenario: exp2-two-obstacles (4 robots, 2 cylinders; reactive controller), one episode, a fixed
horizon of ``--seconds`` of simulated time (the goal check is pushed out of reach so every run
lasts the horizon). The real-time factor is simulated seconds per wall-clock second of the stepped
engine loop, after a warm-up run (JIT caches, model compile). Measured in the same run:

* MuJoCo + lidar sensing (the target: ≥ 20× real time);
* MuJoCo + ideal sensing (the physics alone);
* the 2D stepped engine + lidar sensing (the baseline: same perception, analytic ray caster);

plus the share of the MuJoCo + lidar wall time spent in physics stepping and in ray casting.

Usage: python benchmarks/bench_mujoco.py [--seconds 60] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.mujoco.lidar import RayLidar
from omniform.simulation.mujoco.physics import MujocoPhysics


def _timed(cls: Any, name: str, clock: dict[str, float]) -> Callable[[], None]:
    """Accumulate the wall time of ``cls.name`` in ``clock[name]``; returns the undo."""
    original = getattr(cls, name)

    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            clock[name] = clock.get(name, 0.0) + time.perf_counter() - t0

    setattr(cls, name, wrapper)
    return lambda: setattr(cls, name, original)


def rate(
    over: list[str], seconds: float, repeat: int, clock: dict[str, float] | None = None
) -> tuple[float, float]:
    """Best simulated seconds per wall second, and per CPU second of this process, over ``repeat``
    runs (after one warm-up). The CPU figure is what an unloaded machine would show; on this shared
    machine the wall figure depends on the other jobs."""
    s = load_scenario("exp2-two-obstacles", [*over, f"sim.t_max={seconds}", "goal.tolerance=1e-9",
                                             "success.stall_time=1e9"])
    run_batch(s, log_episodes=(), engine="stepper", seed=0)
    best = 0.0
    best_cpu = 0.0
    for _ in range(repeat):
        undo: list[Callable[[], None]] = []
        if clock is not None:
            clock.clear()
            undo = [_timed(MujocoPhysics, "step", clock), _timed(RayLidar, "true_ranges", clock)]
        t0 = time.perf_counter()
        c0 = time.process_time()
        b = run_batch(s, log_episodes=(), engine="stepper", seed=0)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        for u in undo:
            u()
        end = b.results[0].end_time
        best = max(best, end / wall)
        best_cpu = max(best_cpu, end / cpu)
        if clock is not None:
            clock["wall"] = wall
    return best, best_cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run (default 60)")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per configuration (best is kept)")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}  cpus={os.cpu_count()} python={platform.python_version()} "
          f"numpy={np.__version__} mujoco={mujoco.__version__}")
    print(f"exp2-two-obstacles, 4 robots, lidar 360 beams at 5.5 Hz, {args.seconds:g} s simulated, "
          "dt = 0.01 s")
    clock: dict[str, float] = {}
    mj_lidar = rate(["backend=mujoco", "sensing.mode=lidar"], args.seconds, args.repeat, clock)
    mj_ideal = rate(["backend=mujoco"], args.seconds, args.repeat)
    flat_lidar = rate(["sensing.mode=lidar"], args.seconds, args.repeat)
    print("                        wall clock       CPU time (x real time)")
    print(f"2D stepper  + lidar : {flat_lidar[0]:7.1f}x        {flat_lidar[1]:7.1f}x   (baseline)")
    print(f"MuJoCo      + ideal : {mj_ideal[0]:7.1f}x        {mj_ideal[1]:7.1f}x")
    print(f"MuJoCo      + lidar : {mj_lidar[0]:7.1f}x        {mj_lidar[1]:7.1f}x   "
          f"({mj_lidar[0] / flat_lidar[0]:.2f} of the 2D engine's wall rate; target >= 20x)")
    wall = clock.get("wall", 0.0)
    if wall > 0:
        phys = clock.get("step", 0.0)
        rays = clock.get("true_ranges", 0.0)
        print(f"  share of wall time: physics stepping {phys / wall:5.1%}, MuJoCo ray casts "
              f"{rays / wall:5.1%}, perception + controller + scoring {(wall - phys - rays) / wall:5.1%}")


if __name__ == "__main__":
    main()
