"""A sweep on a real Dask cluster: ``dask scheduler`` and two ``dask worker`` processes on this
machine, ``omniform sweep --scheduler``, one worker killed mid-sweep. Every episode of the sweep
ends up in the store exactly once, as on a user's cluster (docs/experiments.md)."""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import omniform
from omniform.experiments.store import ResultStore
from omniform.experiments.sweep import load_sweep

SWEEP = """\
name: cluster
description: Two gains, safety filter off and a 60 s horizon to keep the episodes short.
base: thesis-numerical
set: {robots.start_noise_sd: 1.0, sim.t_max: 60, controller.safety.enabled: false}
grid:
  controller.gains.c_f: [8, 10]
episodes: 30
seed: {base: 100, per_cell: offset}
chunk: 2
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stored(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
    except sqlite3.Error:  # not created yet
        return 0


def test_a_sweep_survives_a_worker_killed_mid_sweep(tmp_path: Path) -> None:
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    src = str(Path(omniform.__file__).resolve().parents[1])  # the workers import this omniform
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
    common = {"env": env, "cwd": tmp_path, "start_new_session": True}
    logs = [open(tmp_path / f"{name}.log", "w") for name in ("scheduler", "worker0", "worker1")]  # noqa: SIM115
    dask = [sys.executable, "-m", "dask"]
    procs = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=logs[0], stderr=subprocess.STDOUT, **common,
        )
    ]  # fmt: skip
    try:
        for log in logs[1:]:
            worker = [*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--memory-limit", "0"]
            procs.append(subprocess.Popen(worker, stdout=log, stderr=subprocess.STDOUT, **common))
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        sweep_file = tmp_path / "cluster.yaml"
        sweep_file.write_text(SWEEP, encoding="utf-8")
        db = tmp_path / "cluster.db"
        cmd = [sys.executable, "-m", "omniform.cli.main", "sweep", str(sweep_file), "--store", str(db)]
        pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
        run = subprocess.Popen([*cmd, "--scheduler", address, "-q"], **pipes, **common)
        total = 60
        deadline = time.monotonic() + 60
        while _stored(db) == 0 and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        at_kill = _stored(db)
        os.killpg(procs[1].pid, signal.SIGKILL)  # worker 0 with its nanny, mid-sweep
        procs[1].wait(10)
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
        assert 0 < at_kill < total, f"the worker was killed with {at_kill} of {total} episodes stored"
        assert f"{total}/{total} episodes" in out
        sweep = load_sweep(sweep_file)
        with ResultStore(db) as store:
            rows = store.all_rows()
        keys = [(r["scenario_hash"], r["seed"]) for r in rows]
        expected = {(c.scenario_hash, c.seed_base + k) for c in sweep.cells for k in range(c.episodes)}
        assert len(keys) == len(set(keys)) == total and set(keys) == expected
        logs[0].flush()
        assert "Remove worker" in (tmp_path / "scheduler.log").read_text()  # the scheduler saw it go
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)
        for log in logs:
            log.close()
