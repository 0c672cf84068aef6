"""The degradation of a sweep over message loss (issue 15): success and formation RMSE against the
loss rate, one line per delay.

``omniform report`` adds, for every sweep whose grid has ``comms.loss``:

* a table (markdown and CSV ``<sweep>_degradation``): per line (the values of the other grid
  keys, e.g. ``delay=0.1``) and loss rate, the successes as ``k/n`` with the Wilson 95 % interval
  and the median formation RMSE of the cell's episodes (m, SPEC §5);
* the figure ``<sweep>_degradation.png``: success rate with its Wilson interval (left) and median
  formation RMSE (right) against the loss rate, one line per delay.

The built-in sweep ``comms-degradation`` is one (docs/experiments.md, "Measured: lost and late
messages").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omniform.experiments.sweep import fmt_value, short_key

LOSS_KEY = "comms.loss"

__all__ = ["LOSS_KEY", "degradation_lines", "degradation_rows", "plot_degradation", "write_degradation"]


def degradation_lines(grid_keys: Sequence[str], stats: Sequence[Any]) -> dict[str, list[Any]]:
    """The cells (``report.CellStats``) by line label (the other grid keys' values, e.g.
    ``"delay=0.1"``; ``""`` when loss is the only key), each sorted by loss. Empty without a loss key."""
    if LOSS_KEY not in grid_keys:
        return {}
    others = [k for k in grid_keys if k != LOSS_KEY]
    lines: dict[str, list[Any]] = {}
    for s in stats:
        label = ", ".join(f"{short_key(k)}={fmt_value(s.cell.params.get(k))}" for k in others)
        lines.setdefault(label, []).append(s)
    for cells in lines.values():
        cells.sort(key=lambda s: float(s.cell.params[LOSS_KEY]))
    return lines


def degradation_rows(lines: dict[str, list[Any]]) -> list[list[str]]:
    """The table: header, then one row per line and loss rate."""
    rows = [["line", "loss", "successes", "success rate (95 % CI)", "median formation RMSE (m)"]]
    for label, cells in lines.items():
        for s in cells:
            lo, hi = s.interval
            rmse = "" if s.median_formation_rmse is None else f"{s.median_formation_rmse:.4f}"
            rows.append(
                [
                    label or "all",
                    fmt_value(s.cell.params[LOSS_KEY]),
                    f"{s.successes}/{s.n}",
                    f"{100 * s.rate:.1f} % ({100 * lo:.1f}–{100 * hi:.1f})",
                    rmse,
                ]
            )
    return rows


def plot_degradation(name: str, lines: dict[str, list[Any]], path: Path) -> Path:
    """Success rate (Wilson 95 % bars) and median formation RMSE against the loss rate, one line per
    ``lines`` entry (matplotlib Agg); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_e) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    for k, (label, cells) in enumerate(lines.items()):
        shift = 0.5 * (k - (len(lines) - 1) / 2)  # points of one loss rate side by side
        loss = [100 * float(s.cell.params[LOSS_KEY]) + shift for s in cells]
        rate = [100 * s.rate for s in cells]
        err = [
            [100 * (s.rate - s.interval[0]) for s in cells],
            [100 * (s.interval[1] - s.rate) for s in cells],
        ]
        ax_s.errorbar(loss, rate, yerr=err, marker="o", capsize=3, label=label or None)
        rmse = [float("nan") if s.median_formation_rmse is None else s.median_formation_rmse for s in cells]
        ax_e.plot(loss, rmse, marker="o", label=label or None)
    ax_s.set_xlabel("message loss (%)")
    ax_s.set_ylabel("success (%), Wilson 95 %")
    ax_s.set_ylim(min(90.0, ax_s.get_ylim()[0]), 101.0)
    ax_e.set_xlabel("message loss (%)")
    ax_e.set_ylabel("median formation RMSE (m)")
    ax_e.set_ylim(bottom=0.0)
    for ax in (ax_s, ax_e):
        ax.grid(alpha=0.3)
        if any(lines):
            ax.legend(fontsize=8)
    fig.suptitle(f"{name}: degradation with lost and late messages", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_degradation(
    record: Any, stats: Sequence[Any], out: Path, parts: list[str], plots: bool
) -> list[Path]:
    """For a sweep over ``comms.loss``: its degradation table appended to ``parts`` and written as
    ``<sweep>_degradation.md/.csv`` (and ``.png`` with ``plots``); returns the files written."""
    from omniform.experiments.report import markdown_table, slugify, to_csv, write_texts

    lines = degradation_lines(record.grid_keys, stats)
    if not lines:
        return []
    rows = degradation_rows(lines)
    md = (
        f"### {record.name} — degradation with message loss\n\n"
        f"Per line and loss rate: successes out of the cell's episodes with the Wilson 95 % interval, "
        f"and the median formation RMSE.\n\n{markdown_table(rows)}\n"
    )
    parts.append(md)
    stem = out / f"{slugify(record.name)}_degradation"
    written = write_texts({stem.with_suffix(".md"): md, stem.with_suffix(".csv"): to_csv(rows)})
    if plots:
        written.append(plot_degradation(record.name, lines, stem.with_suffix(".png")))
    return written
