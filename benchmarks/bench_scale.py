"""Cost per agent-step against team size (issue 14's scale target: at N = 256 at most 3x that at N = 4,
and at least 2 M agent-steps/s at N = 256, B = 10).

A grid formation (``formation.shape: grid``, 1 m spacing, Delaunay graph) of N robots drives 30 m
past one post in the fused kernel, B episodes of ``--t-max`` s each (start noise 5 cm, no stall
stop), with the safety filter on (the default) and off. Each size is run once to compile and warm
up, then timed (CPU time of this process and wall time, best of ``--repeat``); agent-steps are N x
the steps each episode ran. The cost ratio is of the CPU rates; with more than one numba thread the
wall rate is the throughput of the episodes run in parallel. Prints one line per (N, filter) and
the ratio of each N's cost per agent-step to that of the smallest N measured in the same run.

    NUMBA_NUM_THREADS=1 PYTHONPATH=src python benchmarks/bench_scale.py --sizes 4 16 64 256 -B 10
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numba

from omniform.config import scenario_from_dict
from omniform.simulation.engine import run_batch


def scenario(n: int, t_max: float, safety: bool) -> Any:
    return scenario_from_dict({
        "name": f"scale-{n}",
        "robots": {"start_centroid": [0, 0], "radius": 0.2, "start_noise_sd": 0.05},
        "formation": {"shape": {"type": "grid", "n": n, "spacing": 1.0}, "graph": "delaunay"},
        "goal": {"position": [30, 0]},
        "world": {"obstacles": [{"circle": {"center": [15, 3], "radius": 0.5}}]},
        "sim": {"t_max": t_max, "log_every": 100000},
        "success": {"stall_time": None},
        "planning": {"enabled": False},
        "controller": {"safety": {"enabled": safety}},
    })  # fmt: skip


def rate(n: int, episodes: int, t_max: float, safety: bool, repeat: int) -> tuple[float, float]:
    """Agent-steps per CPU-second and per wall-second, each the best of ``repeat`` timed runs after
    one warm-up run (with several numba threads the episodes run in parallel: the wall rate is then
    the machine's throughput, the CPU rate the cost)."""
    s = scenario(n, t_max, safety)
    run_batch(s, episodes=episodes, seed=0, log_episodes=(), engine="kernel")
    best_cpu = best_wall = 0.0
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        r = run_batch(s, episodes=episodes, seed=0, log_episodes=(), engine="kernel")
        el, wall = time.process_time() - t0, time.perf_counter() - w0
        steps = sum(round(x.end_time / float(s.sim.dt)) for x in r.results) * n
        best_cpu = max(best_cpu, steps / el)
        best_wall = max(best_wall, steps / wall)
    return best_cpu, best_wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 16, 64, 256])
    ap.add_argument("-B", "--episodes", type=int, default=10)
    ap.add_argument("--t-max", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    for safety in (True, False):
        base = None
        for n in args.sizes:
            r, wall = rate(n, args.episodes, args.t_max, safety, args.repeat)
            base = r if base is None else base
            print(
                f"N={n:4d}  safety filter {'on ' if safety else 'off'}  {r / 1e6:7.3f} M agent-steps/CPU-s"
                f"  cost per agent-step x{base / r:5.2f} of N={args.sizes[0]}"
                f"  ({wall / 1e6:.3f} M agent-steps/wall-s on {numba.get_num_threads()} thread(s))",
                flush=True,
            )


if __name__ == "__main__":
    main()
