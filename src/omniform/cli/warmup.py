"""``omniform warmup``: compile and cache the engines' kernels now, in parallel processes.

numba compiles a kernel the first time it runs and caches the build on disk next to its source
(``__pycache__``, kept until a compiled source changes). From a fresh install that first run costs
minutes: about 140 s of CPU for the fused kernel, 220 s for the stepped engine with lidar, 50 s for
the DWA, measured on the 2-core development machine. Parallel processes that start cold compile the
same kernels side by side; ``warmup`` compiles each family once, the families in parallel (one
process each, ``--jobs`` at a time), so a test suite, a sweep's workers or a demo start warm.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

#: Kernel families: name → the short runs (scenario, overrides, engine) that compile them. The
#: first two are the long ones and go first; a family runs its runs in order in one process.
FAMILIES: dict[str, tuple[tuple[str, tuple[str, ...], str], ...]] = {
    "fused kernel": (("exp2-two-obstacles", ("sim.t_max=0.5",), "kernel"),),
    # the thesis variant runs without the safety filter: the fused kernel's lean path (simulation.lean)
    "fused kernel, lean path": (
        ("exp2-two-obstacles", ("sim.t_max=0.5", "controller.variant=thesis"), "kernel"),
    ),
    "stepped engine, ideal and lidar sensing": (
        ("exp2-two-obstacles", ("sim.t_max=0.5",), "stepper"),
        ("exp2-two-obstacles", ("sim.t_max=0.5", "sensing.mode=lidar"), "stepper"),
        # the planner taking over (planning.takeover), which the stepped engine calls from Python
        ("closing-door", ("sim.t_max=0.3", "planning.takeover=0.05"), "stepper"),
    ),
    "DWA": (("exp2-two-obstacles", ("sim.t_max=0.5", "controller.type=dwa"), "auto"),),
    "MuJoCo": (("exp2-two-obstacles", ("sim.t_max=0.1", "backend=mujoco"), "auto"),),
}


def compile_family(name: str) -> tuple[str, float]:
    """Run the family's short runs (compiling what is not cached); returns (name, CPU seconds)."""
    from omniform.config import load_scenario
    from omniform.simulation.engine import run_batch

    t0 = time.process_time()
    for scenario, overrides, engine in FAMILIES[name]:
        run_batch(load_scenario(scenario, list(overrides)), episodes=1, log_episodes=(), engine=engine)
    return name, time.process_time() - t0


def warmup(jobs: int, quiet: bool = False) -> int:
    """Compile every family, ``jobs`` processes at a time; prints one line per family."""
    if jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {jobs}")
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")  # no forked numba or thread state
    with ProcessPoolExecutor(max_workers=min(jobs, len(FAMILIES)), mp_context=ctx) as pool:
        futures = [pool.submit(compile_family, name) for name in FAMILIES]
        for fut in as_completed(futures):
            name, cpu = fut.result()
            if not quiet:
                print(f"compiled: {name} ({cpu:.1f} s CPU)", flush=True)
    if not quiet:
        print(f"every kernel is cached ({time.perf_counter() - t0:.1f} s wall)")
    return 0


def _cmd_warmup(args: argparse.Namespace) -> int:
    return warmup(args.jobs if args.jobs is not None else (os.cpu_count() or 1), args.quiet)


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    """``omniform warmup [--jobs J] [--quiet]``."""
    p = sub.add_parser(
        "warmup",
        help="compile and cache the engines' kernels now (minutes from a fresh install)",
        description=__doc__.splitlines()[0] if __doc__ else None,
    )
    p.add_argument("--jobs", "-j", type=int, help="processes compiling at once (default: the CPU count)")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing")
    p.set_defaults(func=_cmd_warmup)
