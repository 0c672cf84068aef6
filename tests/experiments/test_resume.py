"""A sweep killed with SIGKILL mid-run resumes to exactly the rows of an uninterrupted run;
Ctrl-C stops cleanly."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from omniform.experiments.store import ResultStore
from omniform.experiments.sweep import load_sweep
from omniform.experiments.sweep_run import run_sweep

# Slow enough (small dt) that the store can be caught part-filled: 2 cells x 20 episodes, chunks of 2.
KILL_SWEEP = """\
name: killtest
base: thesis-numerical
set: {robots.start_noise_sd: 1.0, sim.dt: 0.001, sim.t_max: 300, controller.variant: thesis}
grid:
  controller.gains.c_f: [8, 10]
episodes: 20
chunk: 2
"""
TOTAL = 40  # episodes of KILL_SWEEP


def _count(db: Path) -> int:
    try:
        con = sqlite3.connect(str(db), timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


def _start(sweep: Path, db: Path, workers: int) -> subprocess.Popen[str]:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    cmd = [
        sys.executable,
        "-m",
        "omniform.cli.main",
        "sweep",
        str(sweep),
        "--store",
        str(db),
        "--workers",
        str(workers),
    ]
    # Ctrl-C as a terminal would deliver it, even when the suite runs with SIGINT ignored (a
    # background job of a non-interactive shell inherits SIG_IGN, and so would the sweep)
    return subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint
    )


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_part_filled(proc: subprocess.Popen[str], db: Path, low: int, total: int) -> int:
    end = time.monotonic() + 60.0
    while time.monotonic() < end:
        n = _count(db)
        if low <= n < total:
            return n
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(
                f"sweep ended (rc {proc.returncode}) with {n}/{total} rows before it was stopped\n{err}"
            )
        time.sleep(0.005)
    proc.kill()
    pytest.fail("no rows appeared in time")


def test_kill_9_and_resume(tmp_path: Path) -> None:
    sweep_file = tmp_path / "kill.yaml"
    sweep_file.write_text(KILL_SWEEP, encoding="utf-8")
    db = tmp_path / "results.db"
    total = TOTAL
    proc = _start(sweep_file, db, workers=1)
    _wait_part_filled(proc, db, 4, total)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    sweep = load_sweep(sweep_file)
    with ResultStore(db) as store:
        partial = store.all_rows()
    assert 0 < len(partial) < total
    assert len(partial) % 2 == 0  # whole chunks only: one transaction per chunk

    again = _start(sweep_file, db, workers=1)
    out, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert f"{total}/{total} episodes" in out

    expected = {(c.scenario_hash, s) for c in sweep.cells for s in c.seeds}
    con = sqlite3.connect(str(db))
    pairs = con.execute("SELECT scenario_hash, seed FROM episodes").fetchall()
    con.close()
    assert len(pairs) == total and set(pairs) == expected  # no duplicates, nothing missing

    fresh = tmp_path / "fresh.db"
    with ResultStore(fresh, "a") as store:
        run_sweep(sweep, store, workers=1)
    with ResultStore(db) as a, ResultStore(fresh) as b:
        resumed_rows, fresh_rows = a.all_rows(), b.all_rows()
    assert resumed_rows == fresh_rows
    assert [r for r in resumed_rows if r in partial] == partial  # rows from before the kill kept as they were


def test_ctrl_c_stops_cleanly(tmp_path: Path) -> None:
    sweep_file = tmp_path / "kill.yaml"
    sweep_file.write_text(KILL_SWEEP, encoding="utf-8")
    db = tmp_path / "results.db"
    proc = _start(sweep_file, db, workers=2)
    _wait_part_filled(proc, db, 2, TOTAL)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "resume with: omniform sweep" in err
    n = _count(db)
    assert 0 < n < TOTAL and n % 2 == 0
