"""A figure of one scan and what was perceived from it (like thesis Fig. 4.2), headless (Agg)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from omniform.perception.clustering import scan_points
from omniform.perception.lidar import LidarConfig
from omniform.perception.neighbours import NeighbourState
from omniform.perception.pipeline import Perception

__all__ = ["plot_scan"]


def plot_scan(
    ranges: np.ndarray,
    result: Perception | None,
    path: str | Path,
    cfg: LidarConfig | None = None,
    title: str | None = None,
    extent: float | None = None,
) -> Path:
    """Draw a scan in the robot frame and save it to ``path`` (format from the suffix).

    Shows the beam end points (grey), the clusters (one colour each), the detected neighbours
    (their centre estimate, shroud circle and id; LOST ones dashed at their stale estimate), the
    obstacles (fitted circle or polyline and the closest point with its ``away`` vector) and the
    robot at the origin with its heading.

    Args:
        ranges: (beams,) the scan (inf = no return).
        result: :func:`~omniform.perception.pipeline.perceive` output, or ``None`` for points only.
        cfg: the lidar geometry (defaults when omitted).
        extent: half-width of the view in m; by default fitted to the returns (at least 2 m).
    """
    cfg = LidarConfig() if cfg is None else cfg
    r = np.asarray(ranges, dtype=np.float64)
    pts = scan_points(np.where(np.isfinite(r), r, np.inf), cfg)
    fig = Figure(figsize=(7, 7))
    ax = fig.add_subplot(1, 1, 1)
    ax.scatter(pts[:, 0], pts[:, 1], s=4, color="0.7", label="returns", zorder=1)
    if result is not None:
        cmap = matplotlib.colormaps["tab20"]
        for k, c in enumerate(result.clusters):
            ax.scatter(c.points[:, 0], c.points[:, 1], s=10, color=cmap(k % cmap.N), zorder=2)
        nb = result.neighbours
        if nb is not None:
            for j in range(nb.ids.size):
                lost = nb.states[j] == NeighbourState.LOST
                cx, cy = nb.rel[j]
                ax.add_patch(Circle((cx, cy), cfg.shroud_radius, fill=False, color="tab:blue",
                                    linestyle="--" if lost else "-", linewidth=1.2, zorder=3))
                ax.plot([cx], [cy], marker="+", color="tab:blue", markersize=9, zorder=4)
                ax.annotate(f"{int(nb.ids[j])} {NeighbourState(int(nb.states[j])).name.lower()}", (cx, cy),
                            xytext=(6, 6), textcoords="offset points", fontsize=8, color="tab:blue")
        obs = result.obstacles
        for m, shape in enumerate(obs.shapes):
            if shape.kind == "circle":
                ax.add_patch(Circle(tuple(shape.center), shape.radius, fill=False, color="tab:red",
                                    linewidth=1.2, zorder=3))
            elif shape.kind == "polyline":
                for x0, y0, x1, y1 in shape.segments:
                    ax.plot([x0, x1], [y0, y1], color="tab:red", linewidth=1.6, zorder=3)
            q = obs.closest[m]
            ax.plot([q[0]], [q[1]], marker="x", color="black", markersize=7, zorder=5)
            ax.annotate("", xy=(0.0, 0.0), xytext=(q[0], q[1]),
                        arrowprops={"arrowstyle": "->", "color": "0.4", "linewidth": 0.6}, zorder=2)
    ax.add_patch(Circle((0.0, 0.0), cfg.shroud_radius, color="black", zorder=6))
    ax.annotate("", xy=(0.35, 0.0), xytext=(0.0, 0.0),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.5}, zorder=6)
    finite = pts[np.all(np.isfinite(pts), axis=1)]
    if extent is None:
        extent = max(2.0, float(np.abs(finite).max()) * 1.05) if finite.size else 2.0
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.grid(True, linewidth=0.3)
    ax.set_xlabel("x (m, robot frame)")
    ax.set_ylabel("y (m, robot frame)")
    if result is not None:
        nb = result.neighbours
        found = 0 if nb is None else int(nb.valid.sum())
        total = 0 if nb is None else int(nb.ids.size)
        sub = (f"{len(result.clusters)} clusters, neighbours {found}/{total}, "
               f"{result.obstacles.count} obstacles")
        ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=10)
    elif title:
        ax.set_title(title, fontsize=10)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    return out
