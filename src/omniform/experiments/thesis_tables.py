"""The thesis' printed Tables 5.1 and 5.2, and a stored sweep's tables side by side with them.

``omniform report`` adds, for a built-in sweep that reproduces a thesis table (``THESIS_TABLES``,
by sweep name, when its first two grid keys and values are the table's rows and columns):

* per column the thesis' printed total next to each controller variant's, as ``k/n`` with the
  Wilson 95 % interval, and whether the variant's total lies inside the interval of the thesis';
* per cell ``thesis / variant / variant`` counts;
* the spread of the cells: Pearson's χ² test that every cell of a table has one success rate
  (C − 1 degrees of freedom over C cells). Independent cells of 100 episodes scatter by about
  ±5 counts at 45 %; the thesis' cells scatter less (χ² 5.2 on 14 df for Table 5.1, p = 0.98),
  which fits one set of start draws reused in every cell — as the built-in sweeps do;
* the failure causes of each variant, summed over the table;
* a bar chart per column (:func:`omniform.viz.success_bars.plot_success_bars`).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omniform.experiments.sweep import fmt_value, short_key
from omniform.metrics.stats import wilson_interval


@dataclass(frozen=True)
class ThesisTable:
    """One printed thesis table: successes of ``episodes`` runs per cell.

    Attributes:
        name: e.g. ``Table 5.1``.
        sweep: the built-in sweep that reproduces it.
        row_key, col_key: the dotted scenario keys of its rows and columns.
        rows, cols: their values, in printed order.
        counts: successes per cell, ``counts[r][c]``.
        printed_totals: the column totals as printed (Table 5.1's c_α = 400 column sums to 235, not
            the printed 232).
        episodes: runs per cell.
    """

    name: str
    sweep: str
    row_key: str
    col_key: str
    rows: tuple[float, ...]
    cols: tuple[float, ...]
    counts: tuple[tuple[int, ...], ...]
    printed_totals: tuple[int, ...]
    episodes: int = 100

    def column(self, c: int) -> list[int]:
        """The cells of column ``c``."""
        return [row[c] for row in self.counts]

    def cells(self) -> list[int]:
        """Every cell, row by row."""
        return [k for row in self.counts for k in row]


THESIS_TABLES = {
    t.sweep: t
    for t in (
        ThesisTable(
            name="Table 5.1",
            sweep="thesis-table-5-1",
            row_key="controller.gains.c_f",
            col_key="controller.gains.c_alpha",
            rows=(8, 9, 10, 11, 12),
            cols=(300, 400, 500),
            counts=((43, 49, 45), (45, 46, 42), (44, 49, 39), (44, 49, 44), (43, 42, 49)),
            printed_totals=(219, 232, 219),
        ),
        ThesisTable(
            name="Table 5.2",
            sweep="thesis-table-5-2",
            row_key="controller.gains.c_f",
            col_key="controller.gains.c_i",
            rows=(8, 9, 10),
            cols=(0.7, 0.8, 0.9, 1.0),
            counts=((46, 42, 43, 45), (42, 44, 43, 45), (46, 42, 43, 43)),
            printed_totals=(134, 128, 129, 133),
        ),
    )
}


def cell_spread(counts: Sequence[int], n: int) -> tuple[float, int, float]:
    """Pearson's χ² test that cells of ``n`` episodes each, with ``counts`` successes, share one
    success rate: ``(χ², degrees of freedom, p-value)``; ``(0, df, 1)`` when every or no episode
    succeeded (no spread to test)."""
    from scipy.stats import chi2

    df = len(counts) - 1
    total = sum(counts)
    p = total / (n * len(counts)) if counts else 0.0
    if df < 1 or p <= 0.0 or p >= 1.0:
        return 0.0, max(df, 0), 1.0
    stat = sum((k - n * p) ** 2 for k in counts) / (n * p * (1.0 - p))
    return stat, df, float(chi2.sf(stat, df))


def _frac_rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} ({100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}])" if n else "–"


@dataclass
class Comparison:
    """A thesis table next to the stored tables of one sweep (one per controller variant)."""

    thesis: ThesisTable
    variants: list[tuple[str, Any]]  # (label, report.SuccessTable)

    def series(self) -> list[tuple[str, list[tuple[int, int]]]]:
        """Per series (the thesis, then each variant) the column totals ``(successes, episodes)``."""
        t = self.thesis
        out = [("thesis (printed)", [(k, t.episodes * len(t.rows)) for k in t.printed_totals])]
        for label, table in self.variants:
            out.append((label, [table.column_total(c) for c in range(len(t.cols))]))
        return out

    def failures(self) -> dict[str, Counter[str]]:
        """Failure causes summed over each variant's table."""
        out: dict[str, Counter[str]] = {}
        for label, table in self.variants:
            total: Counter[str] = Counter()
            for s in table.cells.values():
                total.update(s.failures)
            out[label] = total
        return out

    def totals_grid(self) -> list[list[str]]:
        """Column totals with Wilson intervals, one row per series, then whether each variant's
        total lies inside the thesis' interval."""
        t = self.thesis
        head = [f"{short_key(t.col_key)} =", *(fmt_value(v) for v in t.cols)]
        series = self.series()
        rows = [head, *([label, *(_frac_rate(k, n) for k, n in kn)] for label, kn in series)]
        for label, kn in series[1:]:
            marks = []
            for (k, n), (kt, nt) in zip(kn, series[0][1], strict=True):
                lo, hi = wilson_interval(kt, nt)
                marks.append("yes" if n and lo <= k / n <= hi else "no")
            rows.append([f"{label} inside the thesis' 95 % interval", *marks])
        return rows

    def cells_grid(self) -> list[list[str]]:
        """Per cell: the thesis' count, then each variant's (``k`` of a full cell, else ``k/n``)."""
        t = self.thesis
        labels = " / ".join(["thesis", *(label for label, _ in self.variants)])
        corner = f"{short_key(t.row_key)} \\ {short_key(t.col_key)} ({labels})"
        rows = [[corner, *(fmt_value(v) for v in t.cols)]]
        for r, rv in enumerate(t.rows):
            line = [fmt_value(rv)]
            for c in range(len(t.cols)):
                parts = [str(t.counts[r][c])]
                for _, table in self.variants:
                    k, n = table.counts(r, c)
                    parts.append(str(k) if n == table.expected else f"{k}/{n}")
                line.append(" / ".join(parts))
            rows.append(line)
        return rows

    def spread_lines(self) -> list[str]:
        """The χ² cell spread of the thesis' table and of each variant's."""
        t = self.thesis
        out = []
        stat, df, p = cell_spread(t.cells(), t.episodes)
        out.append(f"thesis: χ² = {stat:.1f} on {df} df (p = {p:.2f})")
        for label, table in self.variants:
            kn = [table.counts(r, c) for r in range(len(t.rows)) for c in range(len(t.cols))]
            ns = {n for _, n in kn}
            if len(ns) == 1 and 0 not in ns:
                stat, df, p = cell_spread([k for k, _ in kn], ns.pop())
                out.append(f"{label}: χ² = {stat:.1f} on {df} df (p = {p:.2f})")
        return out

    def failure_line(self) -> str:
        """``label: cause count, ...`` per variant."""
        return "; ".join(
            f"{label}: " + (", ".join(f"{k} {v}" for k, v in c.most_common()) or "none")
            for label, c in self.failures().items()
        )

    def totals_note(self) -> str:
        """What the thesis' column totals are (its printed ones, when they differ from its cells)."""
        t = self.thesis
        sums = [sum(t.column(c)) for c in range(len(t.cols))]
        if list(t.printed_totals) == sums:
            return ""
        return f"The thesis' printed totals are used; its cells sum to {', '.join(map(str, sums))}."

    def plot(self, path: Path) -> Path:
        """The bar chart per column of the totals (:func:`omniform.viz.success_bars.plot_success_bars`)."""
        from omniform.viz.success_bars import plot_success_bars

        t = self.thesis
        groups = [f"{short_key(t.col_key)} = {fmt_value(v)}" for v in t.cols]
        return plot_success_bars(path, f"{t.name}: thesis and measured", groups, self.series())


def comparison(record_name: str, tables: Sequence[Any]) -> Comparison | None:
    """The thesis table a sweep reproduces, next to its tables (``report.SuccessTable``), or None
    when the sweep is not one of ``THESIS_TABLES`` or its rows and columns are not the table's."""
    t = THESIS_TABLES.get(record_name)
    if t is None:
        return None
    chosen = []
    for table in tables:
        if table.row_key != t.row_key or table.col_key != t.col_key:
            return None
        if [float(v) for v in table.row_values] != [float(v) for v in t.rows]:
            return None
        if [float(v) for v in table.col_values] != [float(v) for v in t.cols]:
            return None
        variant = table.fixed.get("controller.variant")
        chosen.append((f"variant={variant}" if variant else "measured", table))
    return Comparison(t, chosen) if chosen else None
