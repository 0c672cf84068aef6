"""A results store refuses what is not one, reads without writing, and names every SQLite failure."""

from __future__ import annotations

import hashlib
import os
import sqlite3
import stat
from pathlib import Path
from typing import Any

import pytest

from omniform.experiments.store import APPLICATION_ID, ResultStore, StoreError
from omniform.experiments.sweep import Cell, sweep_from_text

SWEEP = """\
name: tiny
base: thesis-numerical
grid:
  controller.gains.c_f: [8, 10]
episodes: 40
"""


def _row(seed: int) -> dict[str, Any]:
    return {"seed": seed, "success": seed % 2 == 0, "failure": None, "formation_rmse": 0.1 * seed}


def make_store(path: Path, rows: int = 40) -> Path:
    """A real store: the tiny sweep registered and ``rows`` synthetic episodes of its first cell."""
    sweep = sweep_from_text(SWEEP, "tiny.yaml")
    cell: Cell = sweep.cells[0]
    with ResultStore(path, "a") as store:
        store.register_sweep(sweep)
        assert store.insert_rows(sweep.name, cell, [_row(s) for s in range(rows)]) == rows
    return path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def store_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_store(tmp_path_factory.mktemp("store") / "good.db")


def test_a_new_store_is_marked_and_reads_back(store_file: Path) -> None:
    with ResultStore(store_file) as store:
        assert store.count() == 40 and [r.name for r in store.sweeps()] == ["tiny"]
        assert int(store.conn.execute("PRAGMA application_id").fetchone()[0]) == APPLICATION_ID


def test_reading_writes_nothing_not_even_wal(store_file: Path, tmp_path: Path) -> None:
    db = tmp_path / "copy.db"
    db.write_bytes(store_file.read_bytes())
    with sqlite3.connect(db) as con:  # a store left in rollback-journal mode by another tool
        con.execute("PRAGMA journal_mode=DELETE")
    before = _digest(db)
    with ResultStore(db) as store:
        assert store.count() == 40
        with pytest.raises(StoreError, match="is read-only"):
            store.insert_rows("tiny", sweep_from_text(SWEEP).cells[1], [_row(1)])
    assert _digest(db) == before
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"


def test_a_read_only_store_in_a_read_only_folder_can_be_reported(store_file: Path, tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "s.db"
    db.write_bytes(store_file.read_bytes())
    before = _digest(db)
    db.chmod(stat.S_IRUSR | stat.S_IRGRP)
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        with ResultStore(db) as store:
            assert store.count() == 40
    finally:
        folder.chmod(stat.S_IRWXU)
        db.chmod(stat.S_IRUSR | stat.S_IWUSR)
    assert _digest(db) == before


def _foreign(path: Path) -> Path:
    with sqlite3.connect(path) as con:
        con.execute("CREATE TABLE notes (id INTEGER PRIMARY KEY, text TEXT)")
        con.execute("INSERT INTO notes(text) VALUES ('mine')")
    return path


@pytest.mark.parametrize("mode", ["r", "a"])
def test_another_applications_database_is_refused_and_left_alone(tmp_path: Path, mode: str) -> None:
    db = _foreign(tmp_path / "app.db")
    before = _digest(db)
    with pytest.raises(StoreError, match=r"another application's SQLite database \(tables: notes\)"):
        ResultStore(db, mode)  # type: ignore[arg-type]
    assert _digest(db) == before
    assert not Path(f"{db}-wal").exists()


def test_an_empty_file_is_no_store_to_read_but_a_new_one_to_write(tmp_path: Path) -> None:
    db = tmp_path / "empty.db"
    db.touch()
    with pytest.raises(StoreError, match="is an empty file"):
        ResultStore(db)
    assert db.stat().st_size == 0
    with ResultStore(db, "a") as store:
        assert store.count() == 0
    with ResultStore(db) as store:  # now a store with no rows
        assert store.sweeps() == []


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_text("hello\n"), "is not an SQLite database"),
        (lambda p: p.write_bytes(os.urandom(5000)), "is not an SQLite database"),
        (lambda p: None, "no such file"),
    ],
    ids=["directory", "text", "random", "missing"],
)
def test_what_is_no_store_is_named(tmp_path: Path, make: Any, needle: str) -> None:
    db = tmp_path / "x.db"
    make(db)
    with pytest.raises(StoreError, match=needle) as err:
        ResultStore(db)
    assert str(err.value).startswith(f"results store {db}: ")


@pytest.mark.parametrize("size", [100, 1024, 4096, 4097, 8192, 12000, 20000])
@pytest.mark.parametrize("mode", ["r", "a"])
def test_a_truncated_store_is_corrupt_not_a_traceback(
    store_file: Path, tmp_path: Path, size: int, mode: str
) -> None:
    db = tmp_path / "cut.db"
    db.write_bytes(store_file.read_bytes()[:size])
    with pytest.raises(StoreError, match="corrupt or truncated"), ResultStore(db, mode) as store:  # type: ignore[arg-type]
        store.all_rows()
        store.sweeps()


@pytest.mark.parametrize("page", [1, 2, 3])
def test_garbled_pages_are_reported_as_corrupt(store_file: Path, tmp_path: Path, page: int) -> None:
    data = bytearray(store_file.read_bytes())
    size = 4096
    start = max(100, (page - 1) * size)
    data[start : page * size] = b"\xab" * (page * size - start)
    db = tmp_path / "bad.db"
    db.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="corrupt or truncated"), ResultStore(db) as store:
        store.all_rows()
        store.cells(store.sweeps()[0].id)


def test_a_path_through_a_file_cannot_be_opened(tmp_path: Path) -> None:
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(StoreError, match="cannot be opened"):
        ResultStore(f / "s.db", "a")


def test_a_schema_1_store_is_read_without_being_upgraded(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    with sqlite3.connect(db) as con:
        con.executescript(
            "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
            "INSERT INTO meta VALUES ('schema_version', '1');"
            "CREATE TABLE episodes (id INTEGER PRIMARY KEY, scenario_hash TEXT, seed INTEGER, sweep TEXT,"
            " cell INTEGER, params TEXT, episode INTEGER, success INTEGER, code TEXT);"
            "INSERT INTO episodes (scenario_hash, seed, sweep, cell, params, episode, success) "
            "VALUES ('h', 3, 'old', 0, '{}', 0, 1);"
        )
    before = _digest(db)
    with ResultStore(db) as store:
        rows = store.all_rows()
        assert store.sweeps() == [] and store.cells(1) == []
    assert rows[0]["seed"] == 3 and rows[0]["waypoints_missed"] is None and rows[0]["success"] is True
    assert _digest(db) == before
