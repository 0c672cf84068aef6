"""The thesis' Tables 5.1/5.2 next to a sweep's: totals, intervals, cell spread, figure (issue 18)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import matplotlib.image
import pytest

from omniform.experiments.report import CellStats, _thesis_comparison, success_tables
from omniform.experiments.store import CellRecord, SweepRecord
from omniform.experiments.thesis_tables import THESIS_TABLES, cell_spread, comparison

KEYS = ["controller.gains.c_f", "controller.gains.c_i", "controller.variant"]


def _tables(name: str, thesis_shift: int, rows=(8, 9, 10)):  # type: ignore[no-untyped-def]
    """Synthetic Table 5.2 cells: the `thesis` variant at the thesis' counts + shift, `default` at 100."""
    t = THESIS_TABLES["thesis-table-5-2"]
    rec = SweepRecord(1, name, "", "", KEYS, 100)
    stats = []
    k = 0
    for r, c_f in enumerate(rows):
        for c, c_i in enumerate(t.cols):
            for variant in ("thesis", "default"):
                ok = min(100, t.counts[r % 3][c] + thesis_shift) if variant == "thesis" else 100
                params = {KEYS[0]: c_f, KEYS[1]: c_i, KEYS[2]: variant}
                cell = CellRecord(1, k, params, f"h{k}", 0, 100)
                fails = Counter({"trapped": 100 - ok}) if ok < 100 else Counter()
                stats.append(CellStats(cell=cell, n=100, successes=ok, failures=fails))
                k += 1
    return rec, success_tables(rec, stats)


def test_the_thesis_cells_vary_less_than_independent_runs() -> None:
    # issue 18: chi-square 5.2 on 14 df (Table 5.1) and 1.0 on 11 df (Table 5.2)
    stat, df, p = cell_spread(THESIS_TABLES["thesis-table-5-1"].cells(), 100)
    assert (round(stat, 1), df) == (5.2, 14) and p > 0.95
    stat, df, p = cell_spread(THESIS_TABLES["thesis-table-5-2"].cells(), 100)
    assert (round(stat, 1), df) == (1.0, 11) and p > 0.999
    # by hand: cells 40 and 60 of 100 around 50 %: (10² + 10²) / (100 · 0.25) = 8 on 1 df
    assert cell_spread([40, 60], 100)[:2] == (pytest.approx(8.0), 1)
    assert cell_spread([100, 100], 100) == (0.0, 1, 1.0)
    # Table 5.1's printed c_alpha = 400 total is 232; its cells sum to 235
    t = THESIS_TABLES["thesis-table-5-1"]
    assert [sum(t.column(c)) for c in range(3)] == [219, 235, 219] and t.printed_totals == (219, 232, 219)


def test_totals_side_by_side_with_the_thesis_interval() -> None:
    rec, tables = _tables("thesis-table-5-2", thesis_shift=3)
    cmp = comparison(rec.name, tables)
    assert cmp is not None
    grid = cmp.totals_grid()
    assert grid[0] == ["c_i =", "0.7", "0.8", "0.9", "1.0"]
    labels = [row[0] for row in grid]
    assert labels[1:4] == ["thesis (printed)", "variant=thesis", "variant=default"]
    assert grid[1][1].startswith("134/300 (44.7 % [")
    assert grid[2][1].startswith("143/300 (47.7 % [")  # 3 more per cell, 9 more per column
    assert grid[3][1].startswith("300/300 (100.0 %")
    # 143/300 lies in the thesis' 134/300 interval [39.1, 50.3] %; 300/300 does not
    assert grid[4] == ["variant=thesis inside the thesis' 95 % interval", "yes", "yes", "yes", "yes"]
    assert grid[5][1:] == ["no"] * 4
    far = comparison(rec.name, _tables("thesis-table-5-2", thesis_shift=-20)[1])
    assert far is not None and far.totals_grid()[4][1:] == ["no"] * 4
    cells = cmp.cells_grid()
    assert cells[1] == ["8", "46 / 49 / 100", "42 / 45 / 100", "43 / 46 / 100", "45 / 48 / 100"]
    # 1200 episodes, 524 + 12·3 successes
    assert cmp.failures() == {"variant=thesis": Counter({"trapped": 640}), "variant=default": Counter()}
    assert cmp.spread_lines()[0] == "thesis: χ² = 1.0 on 11 df (p = 1.00)"


def test_only_the_thesis_tables_get_a_comparison() -> None:
    assert comparison("my-sweep", _tables("my-sweep", 0)[1]) is None
    # the built-in's name with other rows is not Table 5.2
    assert comparison("thesis-table-5-2", _tables("thesis-table-5-2", 0, rows=(8, 9, 11))[1]) is None


def test_report_writes_the_comparison_and_its_bar_chart(tmp_path: Path) -> None:
    rec, tables = _tables("thesis-table-5-2", thesis_shift=3)
    parts: list[str] = []
    paths = _thesis_comparison(rec.name, tables, tmp_path, parts, plots=True)
    assert sorted(p.name for p in paths) == [
        "thesis-table-5-2_vs_thesis.csv",
        "thesis-table-5-2_vs_thesis.md",
        "thesis-table-5-2_vs_thesis.png",
    ]
    text = parts[0]
    assert text.startswith("### thesis-table-5-2 — next to the thesis' Table 5.2")
    assert "Failure causes over the table: variant=thesis: trapped 640; variant=default: none." in text
    img = matplotlib.image.imread(tmp_path / "thesis-table-5-2_vs_thesis.png")
    assert img.shape[0] > 300 and img.shape[1] > 800 and img.std() > 0.05  # four panels, not blank
    no_plot = _thesis_comparison(rec.name, tables, tmp_path, [], plots=False)
    assert [p.suffix for p in no_plot] == [".md", ".csv"]
