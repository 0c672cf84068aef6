"""The results store keeps the waypoint metrics, and a store written before they existed still opens."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from omniform.experiments.store import METRIC_COLUMNS, SCHEMA_VERSION, ResultStore
from omniform.experiments.sweep import load_sweep
from omniform.experiments.sweep_run import run_sweep

SWEEP = """\
name: squares
base: exp1-square
grid:
  goal.speed: [0.2]
episodes: 2
"""


def test_a_sweep_stores_the_waypoint_metrics(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(SWEEP)
    db = tmp_path / "r.db"
    with ResultStore(db, "a") as store:
        run_sweep(load_sweep(f), store, workers=1)
        rows = store.all_rows()
    assert len(rows) == 2
    for r in rows:
        assert r["success"] and r["waypoints_missed"] == 0
        # the reactive square follows its reference: centimetres from the 2 m square's sides
        assert 0.0 < r["max_path_deviation"] < 0.2


def test_a_schema_1_store_gains_the_new_columns(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    old_cols = [c for c in METRIC_COLUMNS if c[0] not in ("max_path_deviation", "waypoints_missed")]
    con = sqlite3.connect(str(db))
    con.executescript(
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
        "INSERT INTO meta VALUES ('schema_version', '1');"
        "CREATE TABLE episodes (id INTEGER PRIMARY KEY, scenario_hash TEXT NOT NULL, seed INTEGER NOT NULL,"
        " sweep TEXT NOT NULL, cell INTEGER NOT NULL, params TEXT NOT NULL, "
        + ", ".join(f"{n} {t}" for n, t, _ in old_cols)
        + ", UNIQUE (scenario_hash, seed));"
        "INSERT INTO episodes (scenario_hash, seed, sweep, cell, params, episode, success) "
        "VALUES ('h', 7, 'old', 0, '{}', 0, 1);"
    )
    con.commit()
    con.close()
    with ResultStore(db, "a") as store:
        rows = store.all_rows()
        version = store.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0]
    assert int(version) == SCHEMA_VERSION == 2
    assert len(rows) == 1 and rows[0]["seed"] == 7 and rows[0]["success"] is True
    assert rows[0]["max_path_deviation"] is None and rows[0]["waypoints_missed"] is None
    # a store from a newer omniform is refused with a clear message
    con = sqlite3.connect(str(db))
    con.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="schema 99, newer than"):
        ResultStore(db)
