"""Helpers for the sweep, store, report and tune tests: small sweep files written to tmp_path."""

from __future__ import annotations

from pathlib import Path

import pytest

SMALL_SWEEP = """\
name: small
description: Two gains x two variants, 100 s horizon.
base: thesis-numerical
set: {robots.start_noise_sd: 1.0, sim.t_max: 100}
grid:
  controller.gains.c_f: [8, 10]
  controller.gains.c_alpha: [300, 400]
  controller.variant: [thesis, default]
episodes: 12
seed: {base: 5, per_cell: offset}
chunk: 5
"""


@pytest.fixture
def small_sweep(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL_SWEEP, encoding="utf-8")
    return p


@pytest.fixture(scope="session")
def small_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small sweep run inline (one process) into a fresh store; shared, treat as read-only."""
    from omniform.experiments.store import ResultStore
    from omniform.experiments.sweep import load_sweep
    from omniform.experiments.sweep_run import run_sweep

    d = tmp_path_factory.mktemp("small")
    sweep_file = d / "small.yaml"
    sweep_file.write_text(SMALL_SWEEP, encoding="utf-8")
    db = d / "inline.db"
    with ResultStore(db, "a") as store:
        state = run_sweep(load_sweep(sweep_file), store, workers=1)
    assert state.inserted == 96
    return db
