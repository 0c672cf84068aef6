"""Chunks run on a Dask cluster store the same rows as a local run; a local process pool too."""

from __future__ import annotations

from pathlib import Path

from omniform.experiments.store import ResultStore
from omniform.experiments.sweep import load_sweep
from omniform.experiments.sweep_run import run_sweep


def test_dask_cluster_rows_equal_local(small_sweep: Path, small_store: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    sweep = load_sweep(small_sweep)
    db = tmp_path / "dask.db"
    cluster = LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None)
    with cluster, ResultStore(db, "a") as store:
        state = run_sweep(sweep, store, scheduler=cluster.scheduler_address)
    assert state.inserted == sweep.total_episodes
    with ResultStore(db) as a, ResultStore(small_store) as b:
        assert a.all_rows() == b.all_rows()


def test_process_pool_rows_equal_inline(small_sweep: Path, small_store: Path, tmp_path: Path) -> None:
    sweep = load_sweep(small_sweep)
    db = tmp_path / "pool.db"
    with ResultStore(db, "a") as store:
        run_sweep(sweep, store, workers=2)
        again = run_sweep(sweep, store, workers=2)  # nothing left to do
    assert again.computed == 0 and again.stored == sweep.total_episodes
    with ResultStore(db) as a, ResultStore(small_store) as b:
        assert a.all_rows() == b.all_rows()
