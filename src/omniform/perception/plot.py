"""A figure of one scan and what the perception made of it (like thesis Fig. 4.2), headless (Agg)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from omniform.perception.clustering import read_scan, scan_clusters
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.params import ClusterParams, NeighbourState, cluster_param_vector
from omniform.perception.single_scan import ScanResult

__all__ = ["plot_scan"]


def plot_scan(
    ranges: object,
    result: ScanResult | None,
    path: str | Path,
    cfg: LidarConfig | None = None,
    ids: Sequence[int] | None = None,
    title: str | None = None,
    extent: float | None = None,
    cluster_params: ClusterParams | None = None,
) -> Path:
    """Draw a scan in the robot frame and save it to ``path`` (format from the suffix).

    Shows the returns (one colour per cluster, as the perception clusters them), the tracked
    neighbours (their centre estimate, shroud circle, id and state; LOST ones dashed at their stale
    estimate), every obstacle's closest point with its ``away`` vector, and the robot at the origin
    with its heading.

    Args:
        ranges: (beams,) the scan in m (inf = no return).
        result: what :meth:`~omniform.perception.single_scan.ScanPerception.update` returned for
            this scan, or ``None`` for the returns only.
        cfg: the lidar geometry (defaults when omitted).
        ids: the neighbours' robot indices (``ScanPerception.ids``); row numbers when omitted.
        extent: half-width of the view in m; by default fitted to the returns (at least 2 m).
        cluster_params: the clustering the perception ran with (defaults when omitted).
    """
    cfg = LidarConfig() if cfg is None else cfg
    cp = cluster_param_vector(cfg, ClusterParams() if cluster_params is None else cluster_params)
    ang = beam_angles(cfg, body_frame=True)
    mx, my = (float(v) for v in cfg.mount_offset)
    r, px, py, order, start, nc = scan_clusters(read_scan(ranges, cfg.beams), np.cos(ang), np.sin(ang),
                                                mx, my, cp)
    seen = np.isfinite(r)
    fig = Figure(figsize=(7, 7))
    ax = fig.add_subplot(1, 1, 1)
    ax.scatter(px[seen], py[seen], s=4, color="0.7", label="returns", zorder=1)
    cmap = matplotlib.colormaps["tab20"]
    for k in range(nc):
        beams = order[start[k] : start[k + 1]]
        ax.scatter(px[beams], py[beams], s=10, color=cmap(k % cmap.N), zorder=2)
    if result is not None:
        _draw_result(ax, result, cfg, ids)
    ax.add_patch(Circle((0.0, 0.0), cfg.shroud_radius, color="black", zorder=6))
    ax.annotate("", xy=(0.35, 0.0), xytext=(0.0, 0.0),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.5}, zorder=6)
    if extent is None:
        far = float(np.abs(np.concatenate([px[seen], py[seen]])).max()) if seen.any() else 0.0
        extent = max(2.0, far * 1.05)
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.grid(True, linewidth=0.3)
    ax.set_xlabel("x (m, robot frame)")
    ax.set_ylabel("y (m, robot frame)")
    sub = f"{nc} clusters"
    if result is not None:
        sub += (f", neighbours {int(result.valid.sum())}/{result.valid.size}, "
                f"{result.closest.shape[0]} obstacles")
    ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=10)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    return out


def _draw_result(ax: Axes, result: ScanResult, cfg: LidarConfig, ids: Sequence[int] | None) -> None:
    """The neighbours and the obstacles' closest points of one scan onto the axes ``ax``."""
    names = list(range(result.rel.shape[0])) if ids is None else [int(j) for j in ids]
    for j, (cx, cy) in enumerate(result.rel):
        state = NeighbourState(int(result.states[j]))
        ax.add_patch(Circle((cx, cy), cfg.shroud_radius, fill=False, color="tab:blue",
                            linestyle="--" if state == NeighbourState.LOST else "-", linewidth=1.2, zorder=3))
        ax.plot([cx], [cy], marker="+", color="tab:blue", markersize=9, zorder=4)
        ax.annotate(f"{names[j]} {state.name.lower()}", (cx, cy), xytext=(6, 6),
                    textcoords="offset points", fontsize=8, color="tab:blue")
    for qx, qy in result.closest:
        ax.plot([qx], [qy], marker="x", color="black", markersize=7, zorder=5)
        ax.annotate("", xy=(0.0, 0.0), xytext=(qx, qy),
                    arrowprops={"arrowstyle": "->", "color": "0.4", "linewidth": 0.6}, zorder=2)
