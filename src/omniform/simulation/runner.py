"""Run a batch of episodes through the :class:`~omniform.simulation.stepper.EpisodeStepper`, split
over threads when the batch is large."""

from __future__ import annotations

import itertools
import queue
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait

import numba
import numpy as np

from omniform.core.types import Setup
from omniform.simulation.stepper import EpisodeStepper, SteppedRun

#: episodes from which the learning environments run numba's parallel regions on every thread (envs.core)
PARALLEL_MIN_EPISODES = 64
#: robots in the batch (B·N) from which the default splits it: below, a slice's per-step Python work
#: (one call per part and step, whatever B) outweighs what the compiled steps leave to share
PARALLEL_MIN_ROBOTS = 256


class _StoppedError(Exception):
    """A slice's stepping was called off (another slice failed, or the caller was interrupted)."""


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

    Episodes are independent, so a large batch is split into contiguous slices, each stepped by
    its own :class:`EpisodeStepper` in a thread of this process with one numba thread (unless
    numba's threading layer is not thread-safe, :func:`threads_share_numba`): the compiled
    steps release the GIL, so the slices run on separate cores, with nothing to start or copy (a
    worker process took about 1.3 s to start, longer than a 100-episode run steps), and one
    parallel region per step would cost more to launch than a step takes, far more on a loaded
    machine. Results do not depend on the split (nor on the batch: the DWA's planning grid is laid
    around the scenario's nominal start, or an episode's own start outside it, ``control.dwa.batch``).

    Args:
        setup: scenario, compiled arrays, starts (B, N, 2) and seeds.
        sensing, controller, plant: registered part names.
        logged: episode indices whose trajectories are logged (every ``sim.log_every`` steps).
        progress: called (in the calling thread) with the number of episodes that finished since
            the last call.
        workers: slices to step at once; default numba's thread count of the calling thread (one per
            CPU unless set lower, as a sweep's worker processes do) for a batch of at least
            ``PARALLEL_MIN_ROBOTS`` robots in all (B·N) and 2 episodes, else 1.
        on_step: called with the stepper at the start and after every step (then one slice).
    """
    b_total = setup.episodes
    if workers is None:
        big = b_total >= 2 and b_total * setup.robots >= PARALLEL_MIN_ROBOTS
        workers = numba.get_num_threads() if big else 1
    workers = 1 if on_step is not None else max(1, min(int(workers), b_total))
    if workers == 1 or not threads_share_numba():
        return _run_slice(setup, sensing, controller, plant, logged, progress, on_step, None)
    bounds = np.linspace(0, b_total, workers + 1).round().astype(int)
    slices = [(int(lo), int(hi)) for lo, hi in itertools.pairwise(bounds) if hi > lo]
    events: queue.SimpleQueue[int] = queue.SimpleQueue()
    stop = threading.Event()

    def watch(_: EpisodeStepper) -> None:
        if stop.is_set():
            raise _StoppedError

    def job(sub: Setup, mine: list[int]) -> SteppedRun:
        try:
            return _run_slice(sub, sensing, controller, plant, mine, events.put, None, watch)
        except BaseException:
            stop.set()  # the other slices stop at their next step (or compiled stretch of steps)
            raise

    with ThreadPoolExecutor(len(slices), thread_name_prefix="omniform-slice") as pool:
        futures = []
        for lo, hi in slices:
            sub = Setup(
                setup.scenario, setup.compiled, setup.starts[lo:hi], list(setup.seeds[lo:hi]),
                setup.first_episode + lo,
            )
            mine = [e - lo for e in logged if lo <= e < hi]
            futures.append(pool.submit(job, sub, mine))
        try:
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_EXCEPTION)
                _report(events, progress)
                if any(f.exception() is not None for f in finished):
                    break
        except BaseException:  # an interrupt (a slice's failure has set it already)
            stop.set()
            raise
    # every slice has ended here; a failure is raised as itself, not as the stop it caused
    failures = [e for e in (f.exception() for f in futures) if e is not None]
    for e in failures:
        if not isinstance(e, _StoppedError):
            raise e
    return _merge([f.result() for f in futures], slices, logged)


def threads_share_numba() -> bool:
    """Whether numba's threading layer lets several Python threads run its parallel regions at
    once: tbb and omp do; workqueue (numba's fallback where neither library loads) aborts the
    process, so there a batch is stepped in one slice."""
    from numba.np.ufunc import parallel

    parallel._launch_threads()  # picks the layer (numba does so at the first parallel call)
    return bool(numba.threading_layer() != "workqueue")


def _report(events: queue.SimpleQueue[int], progress: Callable[[int], None] | None) -> None:
    """Pass the slices' finished-episode counts queued so far to ``progress``."""
    while True:
        try:
            k = events.get_nowait()
        except queue.Empty:
            return
        if progress is not None:
            progress(k)


def _run_slice(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int],
    progress: Callable[[int], None] | None,
    on_step: Callable[[EpisodeStepper], None] | None,
    check: Callable[[EpisodeStepper], None] | None,
) -> SteppedRun:
    """One slice of :func:`run_stepped` on a single numba thread (numba's count is per thread; the
    caller's is restored); ``check`` as ``EpisodeStepper.run``'s."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return EpisodeStepper(setup, sensing, controller, plant, logged).run(progress, on_step, check)
    finally:
        numba.set_num_threads(threads)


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
