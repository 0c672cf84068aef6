"""Parameter sweeps: sweep files, their cells and chunks, and running them into a results store.

A sweep file (YAML) names a base scenario, optional overrides (``set:``) and a ``grid:`` of
dotted scenario keys to lists of values; the cartesian product of the lists is the sweep's
*cells*. Every cell runs ``episodes`` episodes, cut into *chunks* (one ``run_batch`` call each)
that run in local worker processes or on a Dask cluster. Finished chunks are written to a
:class:`~omniform.experiments.store.ResultStore` by the parent process, so a sweep that was
stopped (Ctrl-C, ``kill -9``) resumes with the same command and only recomputes what is missing.

See ``docs/experiments.md`` for the file format.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationError

from omniform.config import Scenario, ScenarioError, builtin_names, load_scenario, parse_yaml, scenario_hash
from omniform.config.common import MODEL_CONFIG, Int, Problem, short_repr
from omniform.config.errors import problems_from_validation_error
from omniform.config.limits import MAX_EPISODES, MAX_SEED, MAX_SWEEP_CELLS

if TYPE_CHECKING:
    from omniform.experiments.store import ResultStore

log = logging.getLogger("omniform")

BUILTIN_PACKAGE = "omniform.experiments"
BUILTIN_DIR = "builtin_sweeps"

#: Episodes per chunk when a sweep file does not say.
DEFAULT_CHUNK = 100


class SweepError(ValueError):
    """An invalid sweep file. ``str(err)`` is a header line plus one line per problem (path first)."""

    def __init__(self, problems: Sequence[Problem], source: str = "") -> None:
        items: list[Problem] = []
        for p in problems:
            if p not in items:
                items.append((str(p[0]), str(p[1])))
        self.problems = items
        self.source = source
        head = f"invalid sweep {source}" if source else "invalid sweep"
        lines = [f"{p}: {m}" if p else m for p, m in items]
        super().__init__("\n".join([head, *lines]))


# --------------------------------------------------------------------------------------------
# The file model


class SeedPolicy(BaseModel):
    """Seeds of a sweep (``seed:``). ``same``: every cell uses seeds base .. base+episodes-1
    (common random numbers); ``offset``: cell c uses base + c*episodes onwards."""

    model_config = MODEL_CONFIG

    base: Int = Field(default=0, ge=0, le=MAX_SEED, description="First seed, 0..2^62; default 0.")
    per_cell: Literal["same", "offset"] = Field(default="same", description="same | offset; default same.")


GridValues = Annotated[list[Any], Field(min_length=1)]


class SweepFile(BaseModel):
    """A sweep file, validated (unknown keys are an error)."""

    model_config = MODEL_CONFIG

    name: str = Field(default="", description="Sweep name; default the file or built-in name.")
    description: str = Field(default="", description="Free text; the first line is a summary.")
    base: str = Field(
        description="Base scenario: a built-in name or a YAML path (relative to the sweep file)."
    )
    set_: dict[str, Any] = Field(
        default_factory=dict, alias="set", description="Overrides: dotted key -> value."
    )
    grid: dict[str, GridValues] = Field(
        default_factory=dict, description="Dotted scenario key -> list of values; the cells are the product."
    )
    episodes: Int = Field(ge=1, le=MAX_EPISODES, description="Episodes per cell, 1..10^7.")
    seed: SeedPolicy = Field(default_factory=SeedPolicy, description="Seed policy (see SeedPolicy).")
    chunk: Int = Field(
        default=DEFAULT_CHUNK, ge=1, le=MAX_EPISODES, description="Episodes per chunk, 1..10^7; default 100."
    )


# --------------------------------------------------------------------------------------------
# Resolved sweeps


@dataclass(frozen=True)
class Cell:
    """One grid point: its parameters, fully resolved scenario and seed range."""

    index: int
    params: dict[str, Any]
    scenario: Scenario
    scenario_hash: str
    seed_base: int
    episodes: int

    @property
    def label(self) -> str:
        """``c_f=8, c_alpha=300`` (last part of each key)."""
        return _label(self.params)

    @property
    def seeds(self) -> range:
        return range(self.seed_base, self.seed_base + self.episodes)


@dataclass(frozen=True)
class Chunk:
    """Episodes ``seed .. seed+n-1`` of one cell: one ``run_batch`` call."""

    cell: int
    seed: int
    n: int


@dataclass(frozen=True)
class Sweep:
    """A loaded, validated sweep: every cell's scenario has been resolved."""

    name: str
    description: str
    source: str
    content: str
    spec: SweepFile
    cells: list[Cell]

    @property
    def grid_keys(self) -> list[str]:
        return list(self.spec.grid)

    @property
    def total_episodes(self) -> int:
        return sum(c.episodes for c in self.cells)

    @property
    def n_chunks(self) -> int:
        """Number of chunks (without making them)."""
        return sum(-(-c.episodes // self.spec.chunk) for c in self.cells)

    def chunks(self) -> Iterator[Chunk]:
        """All chunks, cell by cell in seed order, made one at a time."""
        for c in self.cells:
            yield from cell_chunks(c, self.spec.chunk)


def cell_chunks(cell: Cell, size: int, skip: frozenset[int] = frozenset()) -> Iterator[Chunk]:
    """The chunks of ``size`` episodes of one cell in seed order, but those whose index is in ``skip``."""
    for k, lo in enumerate(range(0, cell.episodes, size)):
        if k not in skip:
            yield Chunk(cell.index, cell.seed_base + lo, min(size, cell.episodes - lo))


def short_key(key: str) -> str:
    """Last part of a dotted key (``controller.gains.c_f`` -> ``c_f``)."""
    return key.rsplit(".", 1)[-1]


def fmt_value(v: Any) -> str:
    """A grid value for labels and table headers, as written (``8``, ``1.0``, ``0.7``, ``thesis``)."""
    if isinstance(v, (str, int, float)):
        return str(v)
    return json.dumps(v)


def _label(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{short_key(k)}={fmt_value(v)}" for k, v in params.items()) or "base"


def override(key: str, value: Any) -> str:
    """``key=value`` in the ``--set`` syntax (the value as JSON, which is YAML)."""
    return f"{key}={json.dumps(value)}"


# --------------------------------------------------------------------------------------------
# Loading


def _builtin_dir() -> Any:
    return resources.files(BUILTIN_PACKAGE).joinpath(BUILTIN_DIR)


def builtin_sweep_names() -> list[str]:
    """Names of the built-in sweeps, sorted."""
    return sorted(e.name[: -len(".yaml")] for e in _builtin_dir().iterdir() if e.name.endswith(".yaml"))


def list_builtin_sweeps() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every built-in sweep."""
    out = []
    for name in builtin_sweep_names():
        data = parse_yaml(_builtin_dir().joinpath(f"{name}.yaml").read_text(encoding="utf-8"), name)
        desc = str(data.get("description", "")).strip().splitlines() if isinstance(data, Mapping) else []
        out.append((name, desc[0].strip() if desc else ""))
    return out


def _read_source(source: str | Path) -> tuple[str, str, str, Path | None]:
    """``(label, text, name hint, directory for relative paths)`` of a built-in name or a file."""
    if isinstance(source, str) and source in builtin_sweep_names():
        text = _builtin_dir().joinpath(f"{source}.yaml").read_text(encoding="utf-8")
        return source, text, source, None
    path = Path(source)
    if not path.is_file():
        listing = ", ".join(builtin_sweep_names())
        raise SweepError(
            [("sweep", f"{str(source)!r}: no such file, and not a built-in sweep (built-ins: {listing})")],
            source=str(source),
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise SweepError([("sweep", f"cannot read {path}: {err}")], source=str(path)) from None
    return str(path), text, path.stem, path.parent


def load_sweep(source: str | Path) -> Sweep:
    """Load a built-in sweep by name or a sweep YAML file, and resolve every cell's scenario.

    Raises :class:`SweepError` listing every problem: of the file itself, and of any cell whose
    scenario does not load (unknown grid key, invalid value, ...), before anything runs.
    """
    label, text, hint, directory = _read_source(source)
    return sweep_from_text(text, label=label, name_hint=hint, directory=directory)


def sweep_from_text(
    text: str, label: str = "<string>", name_hint: str = "", directory: Path | None = None
) -> Sweep:
    """Parse and validate sweep YAML text (see :func:`load_sweep`)."""
    try:
        data = parse_yaml(text, label)
    except ScenarioError as err:
        raise SweepError(err.problems, source=label) from None
    if not isinstance(data, Mapping):
        raise SweepError(
            [("sweep", f"expected a mapping at the top level, got {short_repr(data)}")], source=label
        )
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as err:
        raise SweepError(problems_from_validation_error(err, SweepFile), source=label) from None
    return _resolve(spec, text, label, name_hint, directory)


def _base_ref(base: str, directory: Path | None) -> str:
    if base in builtin_names():
        return base
    p = Path(base)
    if not p.is_absolute() and directory is not None and (directory / p).is_file():
        return str(directory / p)
    return base


def _origin(path: str, keys: Sequence[str]) -> str | None:
    """The key (of ``keys``) that a problem path belongs to, if any."""
    for k in sorted(keys, key=len, reverse=True):
        if path == k or path.startswith((k + ".", k + "[")):
            return k
    return None


def _resolve(spec: SweepFile, text: str, label: str, name_hint: str, directory: Path | None) -> Sweep:
    found: list[Problem] = []
    for k in spec.grid:
        if k in spec.set_:
            found.append((f"grid.{k}", "also given in set (a key is either fixed or swept)"))
        values = spec.grid[k]
        for i, v in enumerate(values):
            if v in values[:i]:
                found.append((f"grid.{k}[{i}]", f"duplicate value {short_repr(v)}"))
    if found:
        raise SweepError(found, source=label)
    base = _base_ref(spec.base, directory)
    set_overrides = [override(k, v) for k, v in spec.set_.items()]
    keys = list(spec.grid)
    n_cells = math.prod(len(v) for v in spec.grid.values())
    if n_cells > MAX_SWEEP_CELLS:
        sizes = " x ".join(str(len(v)) for v in spec.grid.values())
        raise SweepError(
            [
                (
                    "grid",
                    f"{sizes} = {n_cells:.3g} cells; at most {MAX_SWEEP_CELLS} (each cell's scenario is "
                    "validated before anything runs): split the sweep or use fewer values",
                )
            ],
            source=label,
        )
    cells: list[Cell] = []
    grouped: dict[Problem, list[int]] = {}
    params_of: list[dict[str, Any]] = []
    combos = list(itertools.product(*spec.grid.values())) if keys else [()]
    for index, combo in enumerate(combos):
        params = dict(zip(keys, combo, strict=True))
        params_of.append(params)
        try:
            scenario = load_scenario(base, [*set_overrides, *(override(k, v) for k, v in params.items())])
        except ScenarioError as err:
            for p, m in err.problems:
                key: Problem
                if _origin(p, keys) is not None:
                    key = (f"grid.{p}", m)
                elif _origin(p, list(spec.set_)) is not None:
                    key = (f"set.{p}", m)
                elif p == "scenario" and "built-in" in m:
                    key = ("base", m)
                else:
                    key = (p or "scenario", m)
                grouped.setdefault(key, []).append(index)
            continue
        seed_base = spec.seed.base if spec.seed.per_cell == "same" else spec.seed.base + index * spec.episodes
        cells.append(Cell(index, params, scenario, scenario_hash(scenario), seed_base, spec.episodes))
    if grouped:
        for (p, m), where in grouped.items():
            if len(where) == len(combos) or p.startswith(("set.", "base")):
                found.append((p, m))
            else:
                shown = "; ".join(f"cell {i} ({_label(params_of[i])})" for i in where[:3])
                more = f" and {len(where) - 3} more" if len(where) > 3 else ""
                found.append((p, f"{m} (in {shown}{more})" if keys else m))
        raise SweepError(found, source=label)
    seen: dict[str, int] = {}
    for c in cells:
        if c.scenario_hash in seen:
            found.append(
                ("grid", f"cells {seen[c.scenario_hash]} and {c.index} resolve to the same scenario")
            )
        seen.setdefault(c.scenario_hash, c.index)
    if found:
        raise SweepError(found, source=label)
    name = spec.name or name_hint or "sweep"
    return Sweep(name=name, description=spec.description, source=label, content=text, spec=spec, cells=cells)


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
