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
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from omniform.experiments.sweep import Cell, Sweep

SCHEMA_VERSION = 2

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


class ResultStore:
    """A results store on disk (created if missing). Use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.conn = sqlite3.connect(str(self.path), timeout=60.0)
        self.conn.row_factory = sqlite3.Row
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")
        self.conn.execute("PRAGMA foreign_keys=ON")
        with self.conn:
            self.conn.executescript(SCHEMA)
            self.conn.execute(
                "INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
            )
            self._migrate()

    def _migrate(self) -> None:
        """Bring a store written by an older omniform to this schema (new columns are NULL in the
        old rows); refuse one written by a newer omniform."""
        row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        version = int(row[0])
        if version > SCHEMA_VERSION:
            raise ValueError(
                f"results store {self.path} has schema {version}, newer than this omniform's "
                f"{SCHEMA_VERSION}: upgrade omniform to read it"
            )
        have = {r[1] for r in self.conn.execute("PRAGMA table_info(episodes)")}
        types = {name: tp for name, tp, _ in METRIC_COLUMNS}
        for name in ADDED_COLUMNS:
            if name not in have:
                self.conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} {types[name]}")
        if version < SCHEMA_VERSION:
            self.conn.execute(
                "UPDATE meta SET value=? WHERE key='schema_version'", (str(SCHEMA_VERSION),)
            )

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

    def existing_seeds(self, scenario_hash: str, lo: int, hi: int) -> set[int]:
        """Seeds in ``[lo, hi)`` stored for a scenario hash."""
        cur = self.conn.execute(
            "SELECT seed FROM episodes WHERE scenario_hash=? AND seed>=? AND seed<?", (scenario_hash, lo, hi)
        )
        return {int(r[0]) for r in cur}

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])

    def sweeps(self) -> list[SweepRecord]:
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

    def cells(self, sweep_id: int) -> list[CellRecord]:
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

    def cell_rows(self, cell: CellRecord, columns: Sequence[str] = ROW_COLUMNS) -> list[dict[str, Any]]:
        """The stored episodes of a cell (its hash, its seed range), in seed order, lists decoded."""
        for c in columns:
            if c not in ROW_COLUMNS:
                raise ValueError(f"unknown column {c!r}")
        cur = self.conn.execute(
            f"SELECT {', '.join(columns)} FROM episodes "
            "WHERE scenario_hash=? AND seed>=? AND seed<? ORDER BY seed",
            (cell.scenario_hash, cell.seed_base, cell.seed_base + cell.episodes),
        )
        return [_decode(dict(r)) for r in cur]

    def all_rows(self) -> list[dict[str, Any]]:
        """Every episode row (without the row id), ordered by (scenario_hash, seed), lists decoded."""
        cur = self.conn.execute(f"SELECT {', '.join(ROW_COLUMNS)} FROM episodes ORDER BY scenario_hash, seed")
        return [_decode(dict(r)) for r in cur]


_JSON_COLUMNS = {name for name, _, kind in METRIC_COLUMNS if kind == "json"} | {"params"}


def _decode(row: dict[str, Any]) -> dict[str, Any]:
    for k in list(row):
        if k in _JSON_COLUMNS and row[k] is not None:
            row[k] = json.loads(row[k])
        elif k == "success":
            row[k] = bool(row[k])
    return row
