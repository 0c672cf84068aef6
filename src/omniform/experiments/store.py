"""The results store: one SQLite file (WAL mode) of sweep episodes.

Tables:

``episodes``
    one row per episode: every :class:`~omniform.simulation.engine.EpisodeResult` field (lists
    as JSON text), the sweep and cell that first computed it, the cell's parameters (JSON), the
    seed and the ``scenario_hash`` of the fully resolved cell scenario. ``UNIQUE(scenario_hash,
    seed)``: an episode is stored once (``INSERT OR IGNORE``), and a changed scenario has another
    hash, so its rows never mix with old ones. Rows are shared: two sweeps (or a longer rerun)
    whose cells resolve to the same scenario reuse each other's episodes.
``sweeps``
    one row per sweep name: the sweep file's text, its source, the grid keys and timestamps.
``cells``
    the cells of each sweep: index, parameters, scenario hash, seed range and the resolved
    scenario (JSON). A sweep's episodes are ``episodes`` rows with a cell's hash and a seed in
    the cell's range.

Only the parent process writes, one transaction per finished chunk.

A store is opened read-only (``mode="r"``, what ``omniform report`` does: nothing is written, not
even the switch to WAL, so a store on read-only media or of another user can be read) or for
writing (``mode="a"``, ``omniform sweep``: created if missing). Either mode refuses a file that is
not a results store (a text file, an empty file for reading, another application's SQLite
database) instead of adding tables to it, and every SQLite error (a directory, a corrupt or
truncated file, a read-only store) becomes a :class:`StoreError` that names the file and what to
do.
"""

from __future__ import annotations

import contextlib
import functools
import json
import sqlite3
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Literal, TypeVar, cast

from omniform.experiments.store_file import StoreError, check_file, connect, reason_of

if TYPE_CHECKING:
    from omniform.experiments.sweep import Cell, Sweep

SCHEMA_VERSION = 2

#: ``PRAGMA application_id`` of a results store ("OMNF"): marks the file as omniform's (stores
#: written before it have 0 and are recognised by their ``meta`` table).
APPLICATION_ID = 0x4F4D4E46

#: The tables every results store has (schema 1 stores had only these two).
CORE_TABLES = frozenset({"meta", "episodes"})


#: ``(column, SQL type, kind)`` of the per-episode values (the ``EpisodeResult`` fields, then ``code``,
#: the fingerprint of the simulation code that computed the row); kind "json" = a list as JSON text.
METRIC_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("episode", "INTEGER", "int"),
    ("success", "INTEGER", "bool"),
    ("failure", "TEXT", "text"),
    ("time_to_goal", "REAL", "real"),
    ("min_obstacle_clearance", "REAL", "real"),
    ("min_robot_separation", "REAL", "real"),
    ("formation_rmse", "REAL", "real"),
    ("max_formation_error", "REAL", "real"),
    ("final_formation_error", "REAL", "real"),
    ("distance_rmse_to_robot0", "TEXT", "json"),
    ("distance_sd_to_robot0", "TEXT", "json"),
    ("path_length", "TEXT", "json"),
    ("end_time", "REAL", "real"),
    ("failure_position", "TEXT", "json"),
    ("start_redraws", "INTEGER", "int"),
    ("code", "TEXT", "text"),
    # schema 2: the waypoint metrics (NULL for point goals, and in rows stored by schema 1)
    ("max_path_deviation", "REAL", "real"),
    ("waypoints_missed", "INTEGER", "int"),
)
#: columns added after schema 1, added to an older store's table when it is opened
ADDED_COLUMNS: tuple[str, ...] = ("max_path_deviation", "waypoints_missed")

_METRICS_SQL = ",\n    ".join(f"{name} {tp}" for name, tp, _ in METRIC_COLUMNS)

SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sweeps (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    source TEXT NOT NULL,
    content TEXT NOT NULL,
    grid_keys TEXT NOT NULL,
    episodes INTEGER NOT NULL,
    created REAL NOT NULL,
    updated REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS cells (
    sweep_id INTEGER NOT NULL REFERENCES sweeps(id) ON DELETE CASCADE,
    cell INTEGER NOT NULL,
    params TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    seed_base INTEGER NOT NULL,
    episodes INTEGER NOT NULL,
    scenario TEXT NOT NULL,
    PRIMARY KEY (sweep_id, cell)
);
CREATE TABLE IF NOT EXISTS episodes (
    id INTEGER PRIMARY KEY,
    scenario_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    sweep TEXT NOT NULL,
    cell INTEGER NOT NULL,
    params TEXT NOT NULL,
    {_METRICS_SQL},
    UNIQUE (scenario_hash, seed)
);
"""

#: Columns that describe an episode's content (everything but the row id).
ROW_COLUMNS: tuple[str, ...] = (
    "scenario_hash",
    "seed",
    "sweep",
    "cell",
    "params",
    *(name for name, _, _ in METRIC_COLUMNS),
)


@dataclass(frozen=True)
class SweepRecord:
    """A ``sweeps`` row."""

    id: int
    name: str
    source: str
    content: str
    grid_keys: list[str]
    episodes: int


@dataclass(frozen=True)
class CellRecord:
    """A ``cells`` row."""

    sweep_id: int
    cell: int
    params: dict[str, Any]
    scenario_hash: str
    seed_base: int
    episodes: int


_F = TypeVar("_F", bound=Callable[..., Any])


def _translated(method: _F) -> _F:
    """A :class:`ResultStore` method whose SQLite errors become a :class:`StoreError`."""

    @functools.wraps(method)
    def wrapper(self: ResultStore, *args: Any, **kwargs: Any) -> Any:
        with self._sqlite():
            return method(self, *args, **kwargs)

    return cast(_F, wrapper)


class ResultStore:
    """A results store on disk. Use as a context manager or call :meth:`close`.

    Args:
        path: the SQLite file.
        mode: ``"r"`` read-only (the file must be a results store; nothing is written) or ``"a"``
            read and write (created if missing; an empty file becomes a new store).

    Raises:
        StoreError: the file cannot be opened, or is not a results store (see the module doc).
        ValueError: the store was written by a newer omniform (schema version).
    """

    def __init__(self, path: str | Path, mode: Literal["r", "a"] = "r") -> None:
        if mode not in ("r", "a"):
            raise ValueError(f"mode must be 'r' or 'a', not {mode!r}")
        self.path = Path(path)
        self.mode = mode
        check_file(self.path, mode)
        with self._sqlite():
            self.conn = connect(self.path, mode)
        try:
            with self._sqlite():
                self._open()
        except BaseException:
            self.conn.close()
            raise

    def _open(self) -> None:
        """Recognise (or, writing, create) the store and bring it to this schema."""
        tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        self._tables = tables
        app = int(self.conn.execute("PRAGMA application_id").fetchone()[0])
        ours = app == APPLICATION_ID or (app == 0 and tables >= CORE_TABLES and self._has_version())
        if tables and not ours:
            shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
            raise StoreError(
                self.path,
                f"is another application's SQLite database (tables: {shown}), not a results store; "
                "give a new file (omniform does not add its tables to it)",
            )
        if self.mode == "r":
            if not tables:
                raise StoreError(
                    self.path, "is an empty database, not a results store (run `omniform sweep` into it)"
                )
            self._check_version()
            self._columns = {r[1] for r in self.conn.execute("PRAGMA table_info(episodes)")}
            return
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")
        self.conn.execute("PRAGMA foreign_keys=ON")
        with self.conn:
            self.conn.executescript(SCHEMA)
            self.conn.execute(f"PRAGMA application_id={APPLICATION_ID}")
            self.conn.execute(
                "INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
            )
            self._migrate()
        self._tables = set(CORE_TABLES | {"sweeps", "cells"})
        self._columns = {r[1] for r in self.conn.execute("PRAGMA table_info(episodes)")}

    def _has_version(self) -> bool:
        row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        return row is not None and str(row[0]).isdigit()

    def _check_version(self) -> int:
        """The store's schema version; a store of a newer omniform is refused."""
        row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        if row is None or not str(row[0]).isdigit():
            raise StoreError(self.path, "has no schema version in its meta table: not a results store")
        version = int(row[0])
        if version > SCHEMA_VERSION:
            raise ValueError(
                f"results store {self.path} has schema {version}, newer than this omniform's "
                f"{SCHEMA_VERSION}: upgrade omniform to read it"
            )
        return version

    def _migrate(self) -> None:
        """Bring a store written by an older omniform to this schema (new columns are NULL in the
        old rows); refuse one written by a newer omniform."""
        version = self._check_version()
        have = {r[1] for r in self.conn.execute("PRAGMA table_info(episodes)")}
        types = {name: tp for name, tp, _ in METRIC_COLUMNS}
        for name in ADDED_COLUMNS:
            if name not in have:
                self.conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} {types[name]}")
        if version < SCHEMA_VERSION:
            self.conn.execute("UPDATE meta SET value=? WHERE key='schema_version'", (str(SCHEMA_VERSION),))

    @contextlib.contextmanager
    def _sqlite(self) -> Iterator[None]:
        """Turn the SQLite errors of the block into a :class:`StoreError` naming this store."""
        try:
            yield
        except sqlite3.Error as err:
            raise StoreError(self.path, reason_of(err)) from None

    def _select(self, columns: Sequence[str]) -> str:
        """A select list of episode columns; columns a read-only old store lacks read as NULL."""
        return ", ".join(c if c in self._columns else f"NULL AS {c}" for c in columns)

    # -- lifecycle

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # -- writing

    @_translated
    def register_sweep(self, sweep: Sweep) -> int:
        """Record (or update) a sweep by name with its file content and cells; returns its id."""
        now = time.time()
        with self.conn:
            self.conn.execute(
                "INSERT INTO sweeps(name, source, content, grid_keys, episodes, created, updated) "
                "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT(name) DO UPDATE SET source=excluded.source, "
                "content=excluded.content, grid_keys=excluded.grid_keys, episodes=excluded.episodes, "
                "updated=excluded.updated",
                (
                    sweep.name,
                    sweep.source,
                    sweep.content,
                    json.dumps(sweep.grid_keys),
                    sweep.spec.episodes,
                    now,
                    now,
                ),
            )
            sid = int(self.conn.execute("SELECT id FROM sweeps WHERE name=?", (sweep.name,)).fetchone()[0])
            self.conn.execute("DELETE FROM cells WHERE sweep_id=?", (sid,))
            self.conn.executemany(
                "INSERT INTO cells(sweep_id, cell, params, scenario_hash, seed_base, episodes, scenario) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        sid,
                        c.index,
                        json.dumps(c.params),
                        c.scenario_hash,
                        c.seed_base,
                        c.episodes,
                        json.dumps(c.scenario.model_dump(mode="json"), sort_keys=True),
                    )
                    for c in sweep.cells
                ],
            )
        return sid

    @_translated
    def insert_rows(self, sweep_name: str, cell: Cell, rows: Iterable[Mapping[str, Any]]) -> int:
        """Insert one chunk's episode dicts (``EpisodeResult`` fields) in one transaction.

        ``episode`` is stored as the index within the cell (seed - the cell's first seed).
        Returns the number of rows actually inserted (existing (hash, seed) pairs are ignored).
        """
        params = json.dumps(cell.params)
        values = []
        for r in rows:
            seed = int(r["seed"])
            row: list[Any] = [cell.scenario_hash, seed, sweep_name, cell.index, params]
            for name, _, kind in METRIC_COLUMNS:
                v = seed - cell.seed_base if name == "episode" else r.get(name)
                if kind == "json":
                    row.append(None if v is None else json.dumps(v))
                elif kind == "bool":
                    row.append(int(bool(v)))
                else:
                    row.append(v)
            values.append(row)
        cols = ", ".join(ROW_COLUMNS)
        marks = ", ".join("?" for _ in ROW_COLUMNS)
        with self.conn:
            before = self.conn.total_changes
            self.conn.executemany(f"INSERT OR IGNORE INTO episodes({cols}) VALUES ({marks})", values)
            return self.conn.total_changes - before

    # -- reading

    @_translated
    def code_versions(self, cells: Iterable[CellRecord] | Iterable[Cell]) -> Counter[str]:
        """How many stored rows of these cells each code fingerprint produced."""
        out: Counter[str] = Counter()
        for c in cells:
            cur = self.conn.execute(
                "SELECT code, COUNT(*) FROM episodes "
                "WHERE scenario_hash=? AND seed>=? AND seed<? GROUP BY code",
                (c.scenario_hash, c.seed_base, c.seed_base + c.episodes),
            )
            for code, k in cur:
                out[str(code)] += int(k)
        return out

    @_translated
    def existing_seeds(self, scenario_hash: str, lo: int, hi: int) -> set[int]:
        """Seeds in ``[lo, hi)`` stored for a scenario hash."""
        cur = self.conn.execute(
            "SELECT seed FROM episodes WHERE scenario_hash=? AND seed>=? AND seed<?", (scenario_hash, lo, hi)
        )
        return {int(r[0]) for r in cur}

    @_translated
    def count(self) -> int:
        """Number of stored episodes."""
        return int(self.conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])

    @_translated
    def sweeps(self) -> list[SweepRecord]:
        """Every sweep recorded in the store, in the order they were first run."""
        if "sweeps" not in self._tables:  # a schema 1 store opened read-only
            return []
        cur = self.conn.execute(
            "SELECT id, name, source, content, grid_keys, episodes FROM sweeps ORDER BY id"
        )
        return [
            SweepRecord(
                int(r["id"]),
                r["name"],
                r["source"],
                r["content"],
                json.loads(r["grid_keys"]),
                int(r["episodes"]),
            )
            for r in cur
        ]

    @_translated
    def cells(self, sweep_id: int) -> list[CellRecord]:
        """The cells of a sweep, in cell order."""
        if "cells" not in self._tables:
            return []
        cur = self.conn.execute(
            "SELECT sweep_id, cell, params, scenario_hash, seed_base, episodes FROM cells WHERE sweep_id=? "
            "ORDER BY cell",
            (sweep_id,),
        )
        return [
            CellRecord(
                int(r["sweep_id"]),
                int(r["cell"]),
                json.loads(r["params"]),
                r["scenario_hash"],
                int(r["seed_base"]),
                int(r["episodes"]),
            )
            for r in cur
        ]

    @_translated
    def cell_rows(self, cell: CellRecord, columns: Sequence[str] = ROW_COLUMNS) -> list[dict[str, Any]]:
        """The stored episodes of a cell (its hash, its seed range), in seed order, lists decoded."""
        for c in columns:
            if c not in ROW_COLUMNS:
                raise ValueError(f"unknown column {c!r}")
        cur = self.conn.execute(
            f"SELECT {self._select(columns)} FROM episodes "
            "WHERE scenario_hash=? AND seed>=? AND seed<? ORDER BY seed",
            (cell.scenario_hash, cell.seed_base, cell.seed_base + cell.episodes),
        )
        return [_decode(dict(r)) for r in cur]

    @_translated
    def all_rows(self) -> list[dict[str, Any]]:
        """Every episode row (without the row id), ordered by (scenario_hash, seed), lists decoded."""
        cur = self.conn.execute(
            f"SELECT {self._select(ROW_COLUMNS)} FROM episodes ORDER BY scenario_hash, seed"
        )
        return [_decode(dict(r)) for r in cur]


_JSON_COLUMNS = {name for name, _, kind in METRIC_COLUMNS if kind == "json"} | {"params"}


def _decode(row: dict[str, Any]) -> dict[str, Any]:
    for k in list(row):
        if k in _JSON_COLUMNS and row[k] is not None:
            row[k] = json.loads(row[k])
        elif k == "success":
            row[k] = bool(row[k])
    return row
