"""Agent-steps per second of the reactive law: the fused batch kernel against a per-robot Python loop.

Scenario: thesis-numerical (4 robots, 2 circular obstacles) with start noise SD = 1 m and a 60 s
horizon. An agent-step is one robot advanced by one time step; the kernel's count is taken from
each episode's actual end time (episodes finish individually). The baseline is the same law
(formation, PID group term, Tee avoidance with ζ diffusion, actuator profile) written as a plain
Python loop over robots and neighbours, measured in the same run.

Usage: python benchmarks/bench_reactive.py [--episodes 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numba
import numpy as np

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch


def python_loop_baseline(steps: int) -> float:
    """Agent-steps/s of a per-robot Python implementation of the thesis-variant law."""
    start = [[5.0, 10.0], [5.0, 12.0], [2.0, 10.0], [2.0, 12.0]]
    desired = [[0.0, 0.0], [0.0, 3.0], [-2.0, 0.0], [-2.0, 3.0]]
    nbrs = {0: [1, 2], 1: [0, 3], 2: [0, 3], 3: [1, 2]}
    obstacles = [(4.0, 7.0, 0.75), (1.0, 4.0, 0.75)]
    goal = (-1.0, -1.0)
    c_f, c_p, c_i, c_a, c_z, r_safe, dt = 10.0, 1.0, 0.9, 400.0, 10.0, 0.5, 0.01
    p = [list(x) for x in start]
    v = [[0.0, 0.0] for _ in p]
    zeta = [[0.0, 0.0] for _ in p]
    gamma = [0.0, 0.0]
    t0 = time.perf_counter()
    for _ in range(steps):
        cx = sum(q[0] for q in p) / 4
        cy = sum(q[1] for q in p) / 4
        ex, ey = cx - goal[0], cy - goal[1]
        new_v, dz = [], []
        for i in range(4):
            ux = uy = 0.0
            for j in nbrs[i]:
                ux += c_f * ((p[j][0] - p[i][0]) - (desired[j][0] - desired[i][0]))
                uy += c_f * ((p[j][1] - p[i][1]) - (desired[j][1] - desired[i][1]))
            ax = ay = 0.0
            for ox, oy, r in obstacles:
                dx, dy = p[i][0] - ox, p[i][1] - oy
                n = math.hypot(dx, dy)
                qx, qy = ox + r * dx / n, oy + r * dy / n
                wx, wy = p[i][0] - qx, p[i][1] - qy
                d = math.hypot(wx, wy)
                if d <= r_safe:
                    ax += c_a * wx / (d * d)
                    ay += c_a * wy / (d * d)
            zx = zy = 0.0
            for j in nbrs[i]:
                zx += c_z * (zeta[j][0] - zeta[i][0])
                zy += c_z * (zeta[j][1] - zeta[i][1])
            dz.append((zx + ax, zy + ay))
            ux += -c_p * ex + c_i * gamma[0] + zeta[i][0]
            uy += -c_p * ey + c_i * gamma[1] + zeta[i][1]
            s = math.hypot(ux, uy)
            tx = ty = 0.0
            if s >= 0.03:
                shaped = min(max(s, 0.1 / (1 + math.exp(-(s - 0.04) / 0.0025))), 0.7)
                tx, ty = ux * shaped / s, uy * shaped / s
            dvx, dvy = tx - v[i][0], ty - v[i][1]
            dv = math.hypot(dvx, dvy)
            if dv > dt:
                dvx, dvy = dvx * dt / dv, dvy * dt / dv
            new_v.append((v[i][0] + dvx, v[i][1] + dvy))
        for i in range(4):
            v[i] = list(new_v[i])
            p[i][0] += v[i][0] * dt
            p[i][1] += v[i][1] * dt
            zeta[i][0] += dz[i][0] * dt
            zeta[i][1] += dz[i][1] * dt
        gamma[0] -= ex * dt
        gamma[1] -= ey * dt
    return steps * 4 / (time.perf_counter() - t0)


def kernel_rate(scenario, episodes: int, repeat: int) -> tuple[float, float]:
    """Best agent-steps/s over ``repeat`` runs, and the mean agent-steps per run."""
    dt = scenario.sim.dt
    best = 0.0
    steps = 0.0
    for r in range(repeat):
        out = run_batch(scenario, episodes=episodes, seed=10_000 * r, log_episodes=())
        steps = sum(round(x.end_time / dt) for x in out.results) * scenario.n_robots
        best = max(best, steps / out.wall_time_s)
    return best, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-steps", type=int, default=3000)
    args = ap.parse_args()
    s = load_scenario("thesis-numerical", ["robots.start_noise_sd=1.0", "sim.t_max=60"])
    run_batch(s, episodes=2)  # compile / load the cached kernel
    print(
        f"machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
        f"numba_threads={numba.get_num_threads()} python={platform.python_version()} numpy={np.__version__}"
    )
    base = max(python_loop_baseline(args.baseline_steps) for _ in range(args.repeat))
    print(f"python per-robot loop     : {base:14,.0f} agent-steps/s")
    for b in (1, args.episodes):
        rate, steps = kernel_rate(s, b, args.repeat)
        print(
            f"fused kernel B={b:<5}      : {rate:14,.0f} agent-steps/s  ({steps:,.0f} agent-steps/run)"
            f"  x{rate / base:,.0f} vs loop"
        )


if __name__ == "__main__":
    main()
