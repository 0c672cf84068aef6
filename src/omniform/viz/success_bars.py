"""Success rates as grouped bars with Wilson 95 % intervals: a thesis table against measured ones."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omniform.metrics.stats import wilson_interval

__all__ = ["plot_success_bars"]

COLORS = ("0.55", "tab:red", "tab:blue", "tab:green", "tab:purple")


def plot_success_bars(
    path: str | Path,
    title: str,
    groups: Sequence[str],
    series: Sequence[tuple[str, Sequence[tuple[int, int]]]],
    dpi: int = 110,
) -> Path:
    """One panel per group (a table column) with one bar per series, written as a PNG.

    Each bar is a success rate k/n in %, with its Wilson 95 % interval as an error bar and ``k/n``
    above it; the first series (the reference, e.g. the thesis' printed count) also shades its
    interval across the panel, so a measured bar inside the band agrees with it.

    Args:
        path: output file (parent folders are created).
        title: figure title.
        groups: one label per panel.
        series: ``(label, [(successes, episodes) per group])``, the reference first.
        dpi: resolution of the PNG.

    Returns:
        The path written.
    """
    ng = len(groups)
    fig = Figure(figsize=(2.2 + 2.6 * ng, 4.4), layout="constrained")
    axes = fig.subplots(1, ng, sharey=True, squeeze=False)[0]
    x = np.arange(len(series))
    for g, ax in enumerate(axes):
        for s, (label, counts) in enumerate(series):
            k, n = counts[g]
            rate = 100.0 * k / n if n else 0.0
            lo, hi = (100.0 * v for v in wilson_interval(k, n))
            color = COLORS[s % len(COLORS)]
            if s == 0 and n:
                ax.axhspan(lo, hi, color=color, alpha=0.18, zorder=0)
            ax.bar(x[s], rate, color=color, width=0.7, zorder=2, label=label if g == 0 else None)
            # clipped at 0: at k = n the interval's top is the rate up to rounding
            err = [[max(rate - lo, 0.0)], [max(hi - rate, 0.0)]]
            ax.errorbar(x[s], rate, yerr=err, color="k", capsize=4, linewidth=1.0, zorder=3)
            ax.annotate(f"{k}/{n}", xy=(x[s], hi), xytext=(0, 3), textcoords="offset points", ha="center",
                        va="bottom", fontsize=8)
        ax.set_title(groups[g], fontsize=10)
        ax.set_xticks([])
        ax.set_ylim(0.0, 109.0)
        ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)
    axes[0].set_ylabel("success rate [%] (Wilson 95 % interval)")
    fig.legend(loc="outside lower center", ncol=len(series), fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=12)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
