"""Reports of a results store: thesis-style success tables, heatmaps and the robustness table.

Per sweep in the store:

* success tables in the form of thesis Tables 5.1/5.2: successes per cell over the first two
  grid keys (rows = first key, columns = second key), row and column totals as ``k/n`` and a
  row of Wilson 95 % intervals of the column totals; every further grid key gives one table per
  combination of its values. Written as ``.md`` and ``.csv``; a heatmap ``.png`` of the success
  rate per table;
* ``<sweep>_cells.csv``: one line per cell with counts, rate, Wilson interval, failure causes
  and metric summaries;
* when the rows carry ``distance_rmse_to_robot0``, a robustness table in the form of Table 5.3:
  per cell the RMSE and SD of the error of each robot j's distance to robot 0 (mean over the
  cell's episodes);
* for a built-in sweep that reproduces a thesis table (``thesis-table-5-1``, ``thesis-table-5-2``):
  the thesis' counts next to each variant's with Wilson intervals, the cells' χ² spread, the
  failure causes and a bar chart per column (:mod:`omniform.experiments.thesis_tables`),
  ``<sweep>_vs_thesis.md/.csv/.png``;
* for a sweep over ``comms.loss``: the degradation table and figure, success and formation RMSE
  against the loss rate, one line per delay (:mod:`omniform.experiments.degradation`),
  ``<sweep>_degradation.md/.csv/.png``.

``report.md`` in the output directory holds all tables of all sweeps.
"""

from __future__ import annotations

import csv
import io
import itertools
import re
import statistics
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omniform.core.types import STATUS_NAMES
from omniform.experiments.degradation import write_degradation
from omniform.experiments.store import CellRecord, ResultStore, SweepRecord
from omniform.experiments.sweep import fmt_value, short_key
from omniform.experiments.thesis_tables import comparison
from omniform.metrics.stats import wilson_interval

#: the failure causes counted per cell (every ``failure`` of the run summary)
FAILURES = tuple(name for name in STATUS_NAMES if name is not None)


@dataclass
class CellStats:
    """Aggregates of one cell's stored episodes."""

    cell: CellRecord
    n: int
    successes: int
    failures: Counter[str] = field(default_factory=Counter)
    median_formation_rmse: float | None = None
    median_time_to_goal: float | None = None
    distance_rmse: list[float] = field(default_factory=list)
    distance_sd: list[float] = field(default_factory=list)

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.n)

    @property
    def label(self) -> str:
        return ", ".join(f"{short_key(k)}={fmt_value(v)}" for k, v in self.cell.params.items()) or "base"


@dataclass
class SuccessTable:
    """Successes per cell over two grid keys (for fixed values of any further keys)."""

    sweep: str
    row_key: str | None
    col_key: str | None
    fixed: dict[str, Any]
    row_values: list[Any]
    col_values: list[Any]
    cells: dict[tuple[int, int], CellStats]
    expected: int

    @property
    def title(self) -> str:
        extra = ", ".join(f"{short_key(k)}={fmt_value(v)}" for k, v in self.fixed.items())
        return f"{self.sweep} — {extra}" if extra else self.sweep

    @property
    def slug(self) -> str:
        parts = [self.sweep, *(f"{short_key(k)}-{fmt_value(v)}" for k, v in self.fixed.items())]
        return slugify("_".join(parts))

    def counts(self, r: int, c: int) -> tuple[int, int]:
        s = self.cells.get((r, c))
        return (s.successes, s.n) if s is not None else (0, 0)

    def column_total(self, c: int) -> tuple[int, int]:
        ks = [self.counts(r, c) for r in range(len(self.row_values))]
        return sum(k for k, _ in ks), sum(n for _, n in ks)

    def row_total(self, r: int) -> tuple[int, int]:
        ks = [self.counts(r, c) for c in range(len(self.col_values))]
        return sum(k for k, _ in ks), sum(n for _, n in ks)

    def total(self) -> tuple[int, int]:
        ks = [self.column_total(c) for c in range(len(self.col_values))]
        return sum(k for k, _ in ks), sum(n for _, n in ks)

    def grid(self) -> list[list[str]]:
        """The table as strings: header row, one row per row value, totals, Wilson intervals."""
        corner = (
            f"{short_key(self.row_key or '')} \\ {short_key(self.col_key)}"
            if self.col_key
            else (short_key(self.row_key) if self.row_key else "")
        )
        cols = [fmt_value(v) for v in self.col_values] if self.col_key else ["successes"]
        out = [[corner, *cols, "total"]]
        for r, rv in enumerate(self.row_values):
            line = [fmt_value(rv) if self.row_key else "all"]
            for c in range(len(self.col_values)):
                k, n = self.counts(r, c)
                line.append(str(k) if n == self.expected else f"{k}/{n}")
            line.append(_frac(self.row_total(r)))
            out.append(line)
        for name, fmt in (("total", _frac), ("rate [Wilson 95 %]", _rate)):
            columns = (fmt(self.column_total(c)) for c in range(len(self.col_values)))
            out.append([name, *columns, fmt(self.total())])
        return out

    def markdown(self) -> str:
        g = self.grid()
        what = f"successes out of {self.expected} episodes per cell"
        if self.row_key and self.col_key:
            what += f" (rows {short_key(self.row_key)}, columns {short_key(self.col_key)})"
        elif self.row_key:
            what += f" (rows {short_key(self.row_key)})"
        return f"### {self.title}\n\n{what[0].upper() + what[1:]}.\n\n" + markdown_table(g) + "\n"

    def csv(self) -> str:
        return to_csv(self.grid())


def slugify(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "sweep"


def _frac(kn: tuple[int, int]) -> str:
    return f"{kn[0]}/{kn[1]}"


def _rate(kn: tuple[int, int]) -> str:
    k, n = kn
    if n == 0:
        return "–"
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def markdown_table(rows: Sequence[Sequence[str]]) -> str:
    head, *body = rows
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def to_csv(rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


def write_texts(files: dict[Path, str]) -> list[Path]:
    """Write each text to its path (UTF-8); returns the paths, in order."""
    for p, text in files.items():
        p.write_text(text, encoding="utf-8")
    return list(files)


# --------------------------------------------------------------------------------------------
# Aggregation


def cell_stats(store: ResultStore, cell: CellRecord) -> CellStats:
    rows = store.cell_rows(
        cell,
        (
            "success",
            "failure",
            "formation_rmse",
            "time_to_goal",
            "distance_rmse_to_robot0",
            "distance_sd_to_robot0",
        ),
    )
    s = CellStats(cell=cell, n=len(rows), successes=sum(1 for r in rows if r["success"]))
    s.failures = Counter(str(r["failure"]) for r in rows if not r["success"] and r["failure"])
    rmse = [r["formation_rmse"] for r in rows if r["formation_rmse"] is not None]
    s.median_formation_rmse = statistics.median(rmse) if rmse else None
    ttg = [r["time_to_goal"] for r in rows if r["time_to_goal"] is not None]
    s.median_time_to_goal = statistics.median(ttg) if ttg else None
    for key, attr in (("distance_rmse_to_robot0", "distance_rmse"), ("distance_sd_to_robot0", "distance_sd")):
        per_robot = [r[key] for r in rows if r[key]]  # per robot j >= 1: the mean over the episodes
        m = min((len(d) for d in per_robot), default=0)
        setattr(s, attr, [statistics.fmean(d[j] for d in per_robot) for j in range(m)])
    return s


def _values(cells: Sequence[CellRecord], key: str) -> list[Any]:
    out: list[Any] = []
    for c in cells:
        v = c.params.get(key)
        if v not in out:
            out.append(v)
    return out


def success_tables(record: SweepRecord, stats: Sequence[CellStats]) -> list[SuccessTable]:
    """The Table 5.1/5.2-form tables of one sweep (one per combination of the third+ grid keys)."""
    keys = record.grid_keys
    cells = [s.cell for s in stats]
    row_key = keys[0] if keys else None
    col_key = keys[1] if len(keys) > 1 else None
    extra = keys[2:]
    row_values = _values(cells, row_key) if row_key else [None]
    col_values = _values(cells, col_key) if col_key else [None]
    tables = []
    for combo in itertools.product(*(_values(cells, k) for k in extra)):
        fixed = dict(zip(extra, combo, strict=True))
        chosen: dict[tuple[int, int], CellStats] = {}
        for s in stats:
            p = s.cell.params
            if any(p.get(k) != v for k, v in fixed.items()):
                continue
            r = row_values.index(p.get(row_key)) if row_key else 0
            c = col_values.index(p.get(col_key)) if col_key else 0
            chosen[(r, c)] = s
        if chosen:
            tables.append(
                SuccessTable(
                    record.name, row_key, col_key, fixed, row_values, col_values, chosen, record.episodes
                )
            )
    return tables


def cells_csv(record: SweepRecord, stats: Sequence[CellStats]) -> str:
    keys = record.grid_keys
    head = [
        "cell",
        *keys,
        "episodes",
        "successes",
        "success_rate",
        "wilson_lo",
        "wilson_hi",
        *(f"failure_{f}" for f in FAILURES),
        "median_formation_rmse",
        "median_time_to_goal",
        "scenario_hash",
    ]
    rows: list[list[Any]] = [head]
    for s in stats:
        lo, hi = s.interval
        rows.append(
            [
                s.cell.cell,
                *(fmt_value(s.cell.params.get(k)) for k in keys),
                s.n,
                s.successes,
                f"{s.rate:.4f}",
                f"{lo:.4f}",
                f"{hi:.4f}",
                *(s.failures.get(f, 0) for f in FAILURES),
                "" if s.median_formation_rmse is None else f"{s.median_formation_rmse:.6g}",
                "" if s.median_time_to_goal is None else f"{s.median_time_to_goal:.6g}",
                s.cell.scenario_hash,
            ]
        )
    return to_csv(rows)


def robustness_grid(stats: Sequence[CellStats]) -> list[list[str]] | None:
    """Table 5.3 form: per cell, RMSE and SD of |‖p_j − p_0‖ − ‖p*_j − p*_0‖| per robot j (mean over
    episodes). ``None`` when no row has the distance metrics."""
    with_data = [s for s in stats if s.distance_rmse]
    if not with_data:
        return None
    m = max(len(s.distance_rmse) for s in with_data)
    head = [
        "cell",
        *(f"RMSE robot {j + 1}" for j in range(m)),
        *(f"SD robot {j + 1}" for j in range(m)),
        "episodes",
    ]
    rows = [head]
    for s in with_data:
        rm = [f"{x:.4f}" for x in s.distance_rmse] + [""] * (m - len(s.distance_rmse))
        sd = [f"{x:.4f}" for x in s.distance_sd] + [""] * (m - len(s.distance_sd))
        rows.append([s.label, *rm, *sd, str(s.n)])
    return rows


def heatmap(table: SuccessTable, path: Path) -> Path:
    """Success-rate heatmap of one table (matplotlib Agg), annotated with the counts; returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    nr, nc = len(table.row_values), len(table.col_values)
    rate = np.full((nr, nc), np.nan)
    for (r, c), s in table.cells.items():
        if s.n:
            rate[r, c] = s.rate
    fig, ax = plt.subplots(figsize=(1.2 * nc + 2.5, 0.6 * nr + 1.8))
    im = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
    for (r, c), s in table.cells.items():
        txt = str(s.successes) if s.n == table.expected else f"{s.successes}/{s.n}"
        ax.text(c, r, txt, ha="center", va="center", color="white" if s.rate < 0.6 else "black", fontsize=9)
    ax.set_xticks(range(nc), [fmt_value(v) for v in table.col_values] if table.col_key else [""])
    ax.set_yticks(range(nr), [fmt_value(v) for v in table.row_values] if table.row_key else ["all"])
    ax.set_xlabel(short_key(table.col_key) if table.col_key else "")
    ax.set_ylabel(short_key(table.row_key) if table.row_key else "")
    ax.set_title(f"success rate: {table.title}", fontsize=10)
    fig.colorbar(im, ax=ax, label="success rate")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# The report


def _thesis_comparison(
    name: str, tables: Sequence[SuccessTable], out: Path, parts: list[str], plots: bool
) -> list[Path]:
    """The thesis table this sweep reproduces next to its tables, if any: appended to ``parts`` and
    written as ``<sweep>_vs_thesis.md/.csv(/.png)``; returns the files written."""
    cmp = comparison(name, tables)
    if cmp is None:
        return []
    t = cmp.thesis
    rows = ", ".join(fmt_value(v) for v in t.rows)
    md = (
        f"### {name} — next to the thesis' {t.name}\n\n"
        f"Column totals over {short_key(t.row_key)} ∈ {{{rows}}}, successes with Wilson 95 % intervals."
        f"{' ' + cmp.totals_note() if cmp.totals_note() else ''}\n\n{markdown_table(cmp.totals_grid())}\n\n"
        f"Per cell, successes out of {t.episodes}:\n\n{markdown_table(cmp.cells_grid())}\n\n"
        "Spread of the cells (χ² test of one success rate for all cells): "
        f"{'; '.join(cmp.spread_lines())}.\n\n"
        f"Failure causes over the table: {cmp.failure_line()}.\n"
    )
    parts.append(md)
    stem = f"{slugify(name)}_vs_thesis"
    csv_text = to_csv(cmp.totals_grid()) + "\n" + to_csv(cmp.cells_grid())
    written = write_texts({out / f"{stem}.md": md, out / f"{stem}.csv": csv_text})
    if plots:
        written.append(cmp.plot(out / f"{stem}.png"))
    return written


def write_report(
    store_path: str | Path, out: str | Path, sweeps: Sequence[str] | None = None, plots: bool = True
) -> tuple[str, list[Path]]:
    """Write the report of a store to ``out``; returns the markdown text and the files written."""
    out = Path(out)
    paths: list[Path] = []
    parts = [f"# Results: {Path(store_path).name}\n"]
    with ResultStore(store_path) as store:
        records = store.sweeps()
        if sweeps:
            missing = [n for n in sweeps if n not in {r.name for r in records}]
            if missing:
                known = ", ".join(r.name for r in records) or "none"
                raise ValueError(f"no sweep {missing[0]!r} in {store_path} (sweeps: {known})")
            records = [r for r in records if r.name in sweeps]
        out.mkdir(parents=True, exist_ok=True)
        for rec in records:
            stats = [cell_stats(store, c) for c in store.cells(rec.id)]
            tables = success_tables(rec, stats)
            n = sum(s.n for s in stats)
            expected = rec.episodes * len(stats)
            versions = store.code_versions(store.cells(rec.id))
            note = (
                f" Rows come from {len(versions)} versions of the simulation code."
                if len(versions) > 1
                else ""
            )
            parts.append(f"## {rec.name}\n\n{len(stats)} cells, {n}/{expected} episodes stored.{note}\n")
            for t in tables:
                md = t.markdown()
                parts.append(md)
                paths += write_texts({out / f"{t.slug}.md": md, out / f"{t.slug}.csv": t.csv()})
                if plots:
                    paths.append(heatmap(t, out / f"{t.slug}.png"))
            paths += _thesis_comparison(rec.name, tables, out, parts, plots)
            paths += write_degradation(rec, stats, out, parts, plots)
            stem = slugify(rec.name)
            paths += write_texts({out / f"{stem}_cells.csv": cells_csv(rec, stats)})
            rob = robustness_grid(stats)
            if rob is not None:
                md = (
                    f"### {rec.name} — robustness (Table 5.3 form)\n\n"
                    "Error of each robot's distance to robot 0: "
                    "RMSE and SD over time, mean over the cell's episodes (m).\n\n"
                    + markdown_table(rob)
                    + "\n"
                )
                parts.append(md)
                robust = f"{stem}_robustness"
                paths += write_texts({out / f"{robust}.md": md, out / f"{robust}.csv": to_csv(rob)})
        if not records:
            parts.append("No sweeps in this store.\n")
    text = "\n".join(parts)
    paths += write_texts({out / "report.md": text})
    return text, paths
