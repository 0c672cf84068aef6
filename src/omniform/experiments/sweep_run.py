"""Running a sweep's chunks into a results store, in local worker processes or on a Dask cluster.

Finished chunks are written to a :class:`~omniform.experiments.store.ResultStore` by the parent
process, one transaction each, so a sweep that was stopped (Ctrl-C, ``kill -9``) resumes with the
same command and only recomputes what is missing. Chunks are made as the workers need them, a few
in flight per worker, so a sweep's size costs nothing before it runs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Generator, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING, Any

from omniform.config import Scenario
from omniform.experiments.sweep import Chunk, Sweep, cell_chunks

if TYPE_CHECKING:
    from omniform.experiments.store import ResultStore

log = logging.getLogger("omniform")


# --------------------------------------------------------------------------------------------
# Running one chunk (in a worker)


#: Packages whose source decides the episodes' numbers (fingerprinted into every stored row).
CODE_PACKAGES = ("config", "control", "formation", "metrics", "models", "simulation", "world")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Short SHA-256 of the simulation source (``omniform.{config,control,...}``) and version.

    Stored with every row so a store can tell when rows were computed by different code (the
    scenario hash cannot: it only covers the scenario).
    """
    import omniform

    h = hashlib.sha256(str(getattr(omniform, "__version__", "")).encode())
    root = resources.files("omniform")
    for pkg in CODE_PACKAGES:
        files: list[Any] = []
        stack = [root.joinpath(pkg)]
        while stack:
            d = stack.pop()
            if not d.is_dir():
                continue
            for e in d.iterdir():
                if e.is_dir() and e.name != "__pycache__":
                    stack.append(e)
                elif e.name.endswith((".py", ".yaml")):
                    files.append(e)
        for f in sorted(files, key=lambda e: str(e)):
            h.update(f"{pkg}/{f.name}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def run_chunk(scenario_data: dict[str, Any], seed: int, n: int) -> list[dict[str, Any]]:
    """Run episodes ``seed .. seed+n-1`` of a scenario (given as its JSON dump); one dict per episode
    (the ``EpisodeResult`` fields plus ``code``, the :func:`code_fingerprint` of the worker).

    Module-level and free of state so it can run in a worker process or on a Dask worker.
    """
    from omniform.simulation.engine import run_batch

    scenario = Scenario.model_validate(scenario_data)
    batch = run_batch(scenario, episodes=n, seed=seed, log_episodes=(), chunk=max(n, 1))
    code = code_fingerprint()
    return [{**dataclasses.asdict(r), "code": code} for r in batch.results]


def _init_worker(threads: int, parent: int) -> None:
    """Worker process setup: Ctrl-C is the parent's business; share the cores between workers; exit
    when the parent dies (even by ``kill -9``) instead of finishing orphaned chunks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() != parent:
                os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="omniform-parent-watch", daemon=True).start()
    with contextlib.suppress(Exception):
        import numba

        numba.set_num_threads(max(1, min(threads, int(getattr(numba.config, "NUMBA_NUM_THREADS", threads)))))


def default_workers() -> int:
    """``min(2, cpu count)``."""
    return max(1, min(2, os.cpu_count() or 1))


# --------------------------------------------------------------------------------------------
# Running a sweep


@dataclass
class SweepProgress:
    """Counts of a sweep run (also carried by :class:`SweepInterruptedError`)."""

    total: int
    stored_before: int
    computed: int = 0
    inserted: int = 0

    @property
    def stored(self) -> int:
        return self.stored_before + self.inserted


class SweepInterruptedError(Exception):
    """Raised by :func:`run_sweep` after a clean stop on Ctrl-C (finished chunks are stored)."""

    def __init__(self, progress: SweepProgress) -> None:
        self.progress = progress
        super().__init__(f"interrupted: {progress.stored}/{progress.total} episodes stored")


@dataclass(frozen=True)
class Missing:
    """What a store lacks of a sweep: the chunks to run (made lazily), their episodes, and the
    episodes already stored."""

    chunks: Iterable[Chunk]
    episodes: int
    stored: int


def missing_chunks(sweep: Sweep, store: ResultStore) -> Missing:
    """Chunks with at least one (hash, seed) missing from the store, counted from the stored seeds
    (work proportional to the store, not to the sweep's size)."""
    size = sweep.spec.chunk
    complete: dict[int, frozenset[int]] = {}
    todo = 0
    stored = 0
    for c in sweep.cells:
        have = store.existing_seeds(c.scenario_hash, c.seed_base, c.seed_base + c.episodes)
        stored += len(have)
        per_chunk = Counter((seed - c.seed_base) // size for seed in have)
        full = frozenset(k for k, m in per_chunk.items() if m == min(size, c.episodes - k * size))
        complete[c.index] = full
        todo += c.episodes - sum(min(size, c.episodes - k * size) for k in full)

    def chunks() -> Iterator[Chunk]:
        for c in sweep.cells:
            if len(complete[c.index]) < -(-c.episodes // size):
                yield from cell_chunks(c, size, complete[c.index])

    return Missing(chunks(), todo, stored)


def _iter_local(
    tasks: Iterable[tuple[Chunk, dict[str, Any]]], workers: int
) -> Generator[tuple[Chunk, list[dict[str, Any]]], None, None]:
    if workers <= 1:
        for ch, data in tasks:
            yield ch, run_chunk(data, ch.seed, ch.n)
        return
    threads = max(1, (os.cpu_count() or 1) // workers)
    ctx = multiprocessing.get_context("spawn")
    ex = ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_init_worker, initargs=(threads, os.getpid())
    )
    pending: dict[Future[list[dict[str, Any]]], Chunk] = {}
    queue = iter(tasks)
    # Keep a bounded number of chunks in flight so a Ctrl-C has little to cancel (and the chunks
    # are made as they are needed).
    limit = 2 * workers
    more = True
    try:
        while more or pending:
            while more and len(pending) < limit:
                task = next(queue, None)
                if task is None:
                    more = False
                    break
                ch, data = task
                pending[ex.submit(run_chunk, data, ch.seed, ch.n)] = ch
            if not pending:
                break
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for f in done:
                ch = pending.pop(f)
                yield ch, f.result()
    finally:
        for f in pending:
            f.cancel()
        ex.shutdown(wait=True, cancel_futures=True)


#: Chunks in flight on a Dask cluster per worker thread (more are submitted as these finish).
DASK_IN_FLIGHT = 4


def _iter_dask(
    tasks: Iterable[tuple[Chunk, dict[str, Any]]], client: Any
) -> Generator[tuple[Chunk, list[dict[str, Any]]], None, None]:
    from distributed import as_completed

    queue = iter(tasks)
    futures: dict[Any, Chunk] = {}

    def submit() -> Any:
        task = next(queue, None)
        if task is None:
            return None
        ch, data = task
        f = client.submit(run_chunk, data, ch.seed, ch.n, pure=False)
        futures[f] = ch
        return f

    threads = max(1, sum(dict(client.nthreads()).values()))
    first = [f for f in (submit() for _ in range(DASK_IN_FLIGHT * threads)) if f is not None]
    done = as_completed(first)
    try:
        for f in done:
            yield futures.pop(f), f.result()
            nxt = submit()
            if nxt is not None:
                done.add(nxt)
    finally:
        with contextlib.suppress(Exception):
            client.cancel([f for f in futures if not f.done()])


def run_sweep(
    sweep: Sweep,
    store: ResultStore,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    progress: Callable[[int], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
) -> SweepProgress:
    """Run every chunk of ``sweep`` that the store does not hold yet.

    Args:
        sweep: a loaded sweep.
        store: the results store; rows are written from this process, one transaction per chunk.
        workers: local worker processes (default :func:`default_workers`; 1 = inline).
        scheduler: a Dask scheduler address (``tcp://host:port``); the chunks run on that cluster.
        client: an existing ``distributed.Client`` (instead of ``scheduler``).
        progress: called with the number of episodes of each finished chunk.
        on_start: called once with ``(episodes to compute, episodes already stored)``.

    Raises:
        SweepInterruptedError: on Ctrl-C, after cancelling pending chunks (finished ones are stored).
    """
    store.register_sweep(sweep)
    missing = missing_chunks(sweep, store)
    have = missing.stored
    state = SweepProgress(total=sweep.total_episodes, stored_before=have)
    if have:
        versions = store.code_versions(sweep.cells)
        other = sum(k for code, k in versions.items() if code != code_fingerprint())
        if other:
            log.warning(
                "warning: %d stored episodes of sweep %s were computed by another version of the simulation "
                "code; they are kept (use a new --store to recompute everything)",
                other,
                sweep.name,
            )
    if on_start is not None:
        on_start(missing.episodes, have)
    if not missing.episodes:
        return state
    data = {c.index: c.scenario.model_dump(mode="json") for c in sweep.cells}
    cells = {c.index: c for c in sweep.cells}
    tasks = ((ch, data[ch.cell]) for ch in missing.chunks)
    own_client = None
    if client is None and scheduler is not None:
        from distributed import Client

        own_client = client = Client(scheduler)
    if client is not None:
        results = _iter_dask(tasks, client)
    else:
        results = _iter_local(tasks, workers if workers is not None else default_workers())
    try:
        for ch, rows in results:
            cell = cells[ch.cell]
            state.inserted += store.insert_rows(sweep.name, cell, rows)
            state.computed += len(rows)
            if progress is not None:
                progress(len(rows))
    except KeyboardInterrupt:
        with contextlib.suppress(BaseException):
            results.close()
        raise SweepInterruptedError(state) from None
    finally:
        if own_client is not None:
            with contextlib.suppress(Exception):
                own_client.close()
    return state
