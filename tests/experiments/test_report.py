"""Report tables agree with counts computed directly from the store with SQL."""

from __future__ import annotations

import csv
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from omniform.cli.main import main
from omniform.experiments.report import write_report
from omniform.experiments.store import ResultStore


def _sql(db: Path, query: str, *args: object) -> list[tuple[Any, ...]]:
    con = sqlite3.connect(str(db))
    try:
        return con.execute(query, args).fetchall()
    finally:
        con.close()


def test_report_tables_equal_sql_counts(small_store: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    text, paths = write_report(small_store, out)
    names = {p.name for p in paths}
    for variant in ("thesis", "default"):
        for suffix in (".md", ".csv", ".png"):
            assert f"small_variant-{variant}{suffix}" in names
    assert {"small_cells.csv", "small_robustness.md", "small_robustness.csv", "report.md"} <= names

    per_cell = {
        int(cell): (int(k), int(n))
        for cell, k, n in _sql(small_store, "SELECT cell, SUM(success), COUNT(*) FROM episodes GROUP BY cell")
    }
    with ResultStore(small_store) as store:
        rec = store.sweeps()[0]
        cells = {c.cell: c for c in store.cells(rec.id)}
    with (out / "small_cells.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert {int(r["cell"]): (int(r["successes"]), int(r["episodes"])) for r in rows} == per_cell

    totals = _sql(
        small_store,
        "SELECT json_extract(params, '$.\"controller.variant\"') AS v, "
        "json_extract(params, '$.\"controller.gains.c_alpha\"') AS a, SUM(success), COUNT(*) "
        "FROM episodes GROUP BY v, a",
    )
    for variant in ("thesis", "default"):
        with (out / f"small_variant-{variant}.csv").open(encoding="utf-8") as f:
            grid = list(csv.reader(f))
        assert grid[0] == ["c_f \\ c_alpha", "300", "400", "total"]
        body = {row[0]: row[1:] for row in grid[1:]}
        for i, alpha in enumerate((300, 400)):
            k, n = next((k, n) for v, a, k, n in totals if v == variant and a == alpha)
            assert body["total"][i] == f"{k}/{n}"
            for c_f in (8, 10):
                cell = next(
                    c.cell
                    for c in cells.values()
                    if c.params
                    == {
                        "controller.gains.c_f": c_f,
                        "controller.gains.c_alpha": alpha,
                        "controller.variant": variant,
                    }
                )
                assert body[str(c_f)][i] == str(per_cell[cell][0])  # full cells show the bare count
        assert body["rate [Wilson 95 %]"][0].endswith("]")
    assert "### small — variant=thesis" in text and "| total |" in text

    rmse = _sql(
        small_store,
        "SELECT cell, AVG(json_extract(distance_rmse_to_robot0, '$[0]')) FROM episodes "
        "GROUP BY cell ORDER BY cell",
    )
    with (out / "small_robustness.csv").open(encoding="utf-8") as f:
        rob = list(csv.reader(f))
    assert rob[0][:2] == ["cell", "RMSE robot 1"]
    assert [float(r[1]) for r in rob[1:]] == pytest.approx([float(v) for _, v in rmse], abs=6e-5)


def test_report_cli(small_store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(small_store), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    assert "## small" in capsys.readouterr().out
    assert main(["report", str(small_store), "--out", str(tmp_path / "r"), "--sweep", "nope"]) == 2
    assert "no sweep 'nope'" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing.db")]) == 2
