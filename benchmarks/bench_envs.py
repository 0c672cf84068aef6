"""The learning environments' cost: the single environment's ``step`` beyond the physics at B = 1,
and the vector environment driven by the reactive baseline policy at B = 1000.

    .venv/bin/python benchmarks/bench_envs.py [--scenario exp2-two-obstacles] [--steps 2000]

Physics is the episode stepper alone, stepped from outside with the same commands (sensing,
plant, scoring: ``EpisodeStepper.observe`` + ``act``); the ζ law (the reactive law run beside the
commands for the robots' observed ζ) is timed on its own. Targets (issue 16): overhead ≤ 30 µs per
step at B = 1, ≥ 1 M agent-steps/s at B = 1000. The physics and the environments are stepped in
turn and every call is timed alone (``per_step``: a step's least time over a few runs, averaged
over the steps), so a loaded machine's time slices stay out of the figures and the physics and
the environments share the load; the script prints each figure with its parts. The safety filter
(``controller.safety``) is on in the scenarios by default and costs the reactive law most of its
time; both settings are measured.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

import numba
import numpy as np

from omniform.api import as_scenario, make_setup
from omniform.envs import FormationEnv, FormationVectorEnv, reactive_policy
from omniform.simulation.stepper import EpisodeStepper

SAFETY_OFF = ["controller.safety.enabled=false"]


def per_step(
    fns: Sequence[Callable[[], object]], starts: Sequence[Callable[[], object]], steps: int, repeats: int = 5
) -> list[float]:
    """Time of one call of each of ``fns`` (s), called in turn at every step (a step of each,
    then the next) for ``repeats`` runs of ``steps`` steps, each run from fresh ``starts`` (not
    timed; ``steps`` stays within one episode, and every run does the same work at step k).

    Each call is timed alone; a step's time is its least over the runs and a call's the mean of
    those over the steps. On a shared machine a run of many calls includes the time slices other
    processes take, the least of one step over a few runs does not, and the mean keeps the steps
    that cost more than most (those that log the state); taking the functions in turn gives
    them the same load and caches, so their difference is the overhead.
    """
    times = np.zeros((len(fns), repeats, steps))
    clock = time.perf_counter
    for r in range(repeats):
        for start in starts:
            start()
        for k in range(steps):
            for j, fn in enumerate(fns):
                t0 = clock()
                fn()
                times[j, r, k] = clock() - t0
    return [float(x) for x in times.min(axis=1).mean(axis=1)]


def physics(
    scenario: str, overrides: list[str], u: np.ndarray
) -> tuple[Callable[[], object], Callable[[], object]]:
    """One step of the stepper driven from outside (what the environment wraps), and its restart."""
    setup = make_setup(as_scenario(scenario, overrides), u.shape[0], 0)
    st = EpisodeStepper(setup, "ideal", None, "batch")
    omega = np.zeros(u.shape[:2])

    def step() -> None:
        st.observe()
        st.act(u, omega)

    return step, st.reset


def env_step(env: FormationEnv, action: np.ndarray) -> tuple[Callable[[], object], Callable[[], object]]:
    def step() -> None:
        env.step(action)

    return step, lambda: env.reset(seed=0)


def single(scenario: str, steps: int) -> None:
    print(f"single environment, B = 1, {scenario}, safety filter off, one numba thread")
    numba.set_num_threads(1)
    env = FormationEnv(scenario, overrides=SAFETY_OFF, zeta_law=None)
    n = env.core.robots
    action = np.zeros((n, 2), dtype=np.float32)
    action[:, 0] = 0.3
    law_env = FormationEnv(scenario, overrides=SAFETY_OFF)
    parts = [physics(scenario, SAFETY_OFF, action[None].astype(np.float64)), env_step(env, action)]
    parts.append(env_step(law_env, action))
    phys, bare, with_law = per_step([p[0] for p in parts], [p[1] for p in parts], steps)
    print(f"  physics (stepper observe + act)      {phys * 1e6:8.1f} us/step")
    print(f"  env.step, no zeta law                {bare * 1e6:8.1f} us/step")
    print(f"  env.step, zeta law reactive          {with_law * 1e6:8.1f} us/step")
    print(f"  overhead beyond the physics          {(bare - phys) * 1e6:8.1f} us/step  (target <= 30)")
    print(f"  the zeta law                         {(with_law - bare) * 1e6:8.1f} us/step")


def vector(scenario: str, episodes: int, steps: int, overrides: list[str], threads: int) -> float:
    envs = FormationVectorEnv(episodes, scenario, overrides=overrides, threads=threads)
    policy = reactive_policy(envs)
    n = envs.core.robots

    def step() -> None:
        envs.step(policy())

    (t,) = per_step([step], [lambda: envs.reset(seed=0)], steps, repeats=3)
    return episodes * n / t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="exp2-two-obstacles")
    parser.add_argument(
        "--steps", type=int, default=1000, help="steps per timing at B = 1, within one episode (default 1000)"
    )
    parser.add_argument(
        "--episodes", type=int, default=1000, help="B of the vector environment (default 1000)"
    )
    args = parser.parse_args()
    single(args.scenario, args.steps)
    vsteps = max(20, args.steps // 10)
    print(f"vector environment, B = {args.episodes}, reactive baseline policy, {vsteps} steps per timing")
    for label, overrides in (("safety filter off", SAFETY_OFF), ("safety filter on ", [])):
        for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            rate = vector(args.scenario, args.episodes, vsteps, overrides, threads)
            print(f"  {label}, {threads} numba thread(s)   {rate / 1e6:6.2f} M agent-steps/s  (target >= 1)")


if __name__ == "__main__":
    main()
