"""The comms degradation sweep (issue 15): a sweep over ``comms.loss`` × ``comms.delay`` gets a
degradation table and figure in its report, and its cells are plain runs of the same scenario and
seeds."""

from __future__ import annotations

import csv
import statistics
from pathlib import Path

import pytest

import omniform
from omniform.experiments.report import write_report
from omniform.experiments.store import ResultStore
from omniform.experiments.sweep import load_sweep, sweep_from_text
from omniform.experiments.sweep_run import run_sweep

EPISODES = 6
TINY = f"""\
name: tiny-comms
base: exp2-two-obstacles
set: {{robots.start_noise_sd: 0.2}}
grid:
  comms.loss: [0.0, 0.5]
  comms.delay: [0.0, 0.1]
episodes: {EPISODES}
seed: {{base: 40, per_cell: same}}
chunk: 3
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    d = tmp_path_factory.mktemp("comms")
    with ResultStore(d / "comms.db", "a") as store:
        assert run_sweep(sweep_from_text(TINY, "tiny.yaml"), store, workers=1).inserted == 4 * EPISODES
    text, _ = write_report(d / "comms.db", d / "report")
    return text, d / "report"


def _rows(out: Path) -> dict[tuple[str, str], dict[str, str]]:
    with open(out / "tiny-comms_degradation.csv", encoding="utf-8") as f:
        return {(r["line"], r["loss"]): r for r in csv.DictReader(f)}


def test_report_writes_the_degradation_figure_and_table(report: tuple[str, Path]) -> None:
    text, out = report
    png = out / "tiny-comms_degradation.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "### tiny-comms — degradation with message loss" in text
    # one line per delay, each over the loss rates in order
    assert list(_rows(out)) == [
        ("delay=0.0", "0.0"), ("delay=0.0", "0.5"), ("delay=0.1", "0.0"), ("delay=0.1", "0.5"),
    ]  # fmt: skip


@pytest.mark.parametrize(("delay", "overrides"), [("0.0", []), ("0.1", ["comms.delay=0.1"])])
def test_no_loss_cells_equal_plain_runs(report: tuple[str, Path], delay: str, overrides: list[str]) -> None:
    """The 0-loss cells: what ``omniform.run`` gives for the base scenario, the sweep's ``set:`` and the
    cell's delay (none at 0: a comms section without loss or delay is no comms section), same seeds."""
    _, out = report
    plain = omniform.run(
        "exp2-two-obstacles", EPISODES, 40, overrides=["robots.start_noise_sd=0.2", *overrides]
    ).episodes
    median = statistics.median(e.formation_rmse for e in plain)
    row = _rows(out)[(f"delay={delay}", "0.0")]
    assert row["successes"] == f"{sum(e.success for e in plain)}/{EPISODES}"
    assert float(row["median formation RMSE (m)"]) == pytest.approx(median, abs=5e-5)  # 4 decimals
    with open(out / "tiny-comms_cells.csv", encoding="utf-8") as f:
        cell = next(r for r in csv.DictReader(f) if (r["comms.loss"], r["comms.delay"]) == ("0.0", delay))
    assert float(cell["median_formation_rmse"]) == pytest.approx(median, rel=1e-5)  # 6 digits


def test_builtin_sweep_is_the_documented_grid() -> None:
    sw = load_sweep("comms-degradation")
    assert sw.grid_keys == ["comms.loss", "comms.delay"]
    assert [c.params["comms.loss"] for c in sw.cells[::3]] == [0.0, 0.1, 0.2, 0.3, 0.5]
    assert [c.params["comms.delay"] for c in sw.cells[:3]] == [0.0, 0.1, 0.3]
    assert sw.spec.base == "exp2-two-obstacles" and sw.spec.episodes == 200
