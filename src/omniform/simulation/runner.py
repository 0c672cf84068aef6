"""Run a batch of episodes through the :class:`~omniform.simulation.stepper.EpisodeStepper`, split
over processes when the batch is large."""

from __future__ import annotations

import itertools
import multiprocessing
import os
import queue
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numba
import numpy as np

from omniform.config.plugins import PLUGIN_PREFIX, load_plugins
from omniform.core import registry
from omniform.core.types import Setup
from omniform.simulation.stepper import EpisodeStepper, SteppedRun

PARALLEL_MIN_EPISODES = 64


def run_stepped(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int] = (),
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
    on_step: Callable[[EpisodeStepper], None] | None = None,
) -> SteppedRun:
    """Step every episode of ``setup`` to its end with the named parts.

    Episodes are independent, so a large batch is split into contiguous slices stepped in
    separate processes (one numba thread each): a parallel region per step would cost more to
    launch than a step takes, and far more on a loaded machine. Results do not depend on the split.

    Args:
        setup: scenario, compiled arrays, starts (B, N, 2) and seeds.
        sensing, controller, plant: registered part names.
        logged: episode indices whose trajectories are logged (every ``sim.log_every`` steps).
        progress: called with the number of episodes that finished since the last call.
        workers: processes to use; default one per CPU for B ≥ ``PARALLEL_MIN_EPISODES``, else 1.
        on_step: called with the stepper at the start and after every step (then one process).
    """
    b_total = setup.episodes
    if workers is None:
        workers = (os.cpu_count() or 1) if b_total >= PARALLEL_MIN_EPISODES else 1
    workers = 1 if on_step is not None else max(1, min(int(workers), b_total))
    if workers == 1:
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return EpisodeStepper(setup, sensing, controller, plant, logged).run(progress, on_step)
        finally:
            numba.set_num_threads(threads)
    bounds = np.linspace(0, b_total, workers + 1).round().astype(int)
    slices = [(int(lo), int(hi)) for lo, hi in itertools.pairwise(bounds) if hi > lo]
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(len(slices), mp_context=ctx) as pool:
        events = manager.Queue()
        futures = []
        for lo, hi in slices:
            sub = Setup(
                setup.scenario, setup.compiled, setup.starts[lo:hi], list(setup.seeds[lo:hi]),
                setup.first_episode + lo,
            )
            mine = [e - lo for e in logged if lo <= e < hi]
            job = (sub, sensing, controller, plant, mine, events, _portable())
            futures.append(pool.submit(_run_slice, *job))
        done = 0
        while done < b_total:
            try:
                k = events.get(timeout=0.5)
            except queue.Empty:
                if all(f.done() for f in futures):
                    break
                continue
            done += k
            if progress is not None:
                progress(k)
        parts = [f.result() for f in futures]
    return _merge(parts, slices, logged)


def _run_slice(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int],
    events: Any,
    table: dict[str, dict[str, registry.Part]],
) -> SteppedRun:
    """One process's share of :func:`run_stepped` (single numba thread)."""
    load_plugins(setup.scenario.plugins, None)  # they register their parts here too
    registry.restore(table)
    numba.set_num_threads(1)
    return EpisodeStepper(setup, sensing, controller, plant, logged).run(events.put)


def _portable() -> dict[str, dict[str, registry.Part]]:
    """The registry without the entries a scenario's plugin files made (a worker process cannot
    unpickle what a file imported under a generated module name defines; it imports the plugins
    itself)."""

    def portable(part: registry.Part) -> bool:
        return not any(
            getattr(t, "__module__", "").startswith(PLUGIN_PREFIX) for t in (part.batch, part.robot)
        )

    return {k: {n: p for n, p in v.items() if portable(p)} for k, v in registry.snapshot().items()}


def _merge(
    parts: Sequence[SteppedRun], slices: Sequence[tuple[int, int]], logged: Sequence[int]
) -> SteppedRun:
    """The slices' outputs as one run (logs in the order of ``logged``)."""
    first = parts[0]
    log = np.zeros((max(len(logged), 1), *first.log.shape[1:]))
    log_zeta = np.zeros((max(len(logged), 1), *first.log_zeta.shape[1:]))
    log_yaw = np.zeros((max(len(logged), 1), *first.log_zeta.shape[1:3]))
    plans: dict[int, np.ndarray] = {}
    log_ref = np.zeros((max(len(logged), 1), *first.log_ref.shape[1:]))
    for k, e in enumerate(logged):
        for part, (lo, hi) in zip(parts, slices, strict=True):
            if lo <= e < hi:
                j = [x - lo for x in logged if lo <= x < hi].index(e - lo)
                log[k], log_zeta[k], log_ref[k] = part.log[j], part.log_zeta[j], part.log_ref[j]
                if part.log_yaw is not None:
                    log_yaw[k] = part.log_yaw[j]
                if (e - lo) in part.planned:
                    plans[e] = part.planned[e - lo]
    return SteppedRun(
        score=np.concatenate([p.score for p in parts]),
        path_len=np.concatenate([p.path_len for p in parts]),
        dist_err=np.concatenate([p.dist_err for p in parts]),
        log=log,
        log_zeta=log_zeta,
        log_ref=log_ref,
        extras=[x for p in parts for x in p.extras],
        log_yaw=log_yaw,
        planned=plans,
    )
