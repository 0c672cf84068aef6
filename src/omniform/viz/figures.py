"""Static figures of one episode: thesis Fig. 5.1 (:func:`plot_run`) and Figs. 5.2–5.5
(:func:`plot_distance_errors`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from omniform.simulation.trajectory import Trajectory
from omniform.viz._draw import (
    distance_errors,
    draw_formation,
    draw_goal,
    draw_obstacles_final,
    robot_colors,
    style_map_axes,
)
from omniform.viz.scene import SceneDrawing, scene_bounds

__all__ = ["plot_distance_errors", "plot_run"]

MAX_LEGEND_ROBOTS = 10


def _snapshot_indices(t: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` samples evenly spread in time, first and last included."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    targets = np.linspace(float(t[0]), float(t[-1]), max(1, count))
    idx = np.searchsorted(t, targets).clip(0, len(t) - 1)
    return np.unique(idx)


def _draw_paths(ax: Axes, scene: SceneDrawing, traj: Trajectory, snapshots: int) -> None:
    """Panel of robot paths over obstacles, safe outlines, goal and formation snapshots."""
    pos = np.asarray(traj.positions, dtype=float)
    n = pos.shape[1]
    colors = robot_colors(n)
    draw_obstacles_final(ax, scene, traj.obstacle_offsets)
    draw_goal(ax, scene)
    bounds = scene_bounds(scene, pos, traj.obstacle_offsets)
    span = max(bounds[1] - bounds[0], bounds[3] - bounds[2])
    placed: list[np.ndarray] = []
    for k in _snapshot_indices(np.asarray(traj.t), snapshots):
        draw_formation(ax, scene, pos[k], colors, alpha=0.55)
        # time label just above the formation, skipped where it would overlap an earlier one
        where = np.array([pos[k, :, 0].mean(), pos[k, :, 1].max() + 0.03 * span])
        if any(abs(where[0] - q[0]) < 0.09 * span and abs(where[1] - q[1]) < 0.04 * span for q in placed):
            continue
        placed.append(where)
        ax.annotate(f"t={traj.t[k]:.0f} s", xy=tuple(where), fontsize=7, ha="center", va="bottom",
                    color="0.15", zorder=7,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75})
    for i in range(n):
        label = f"robot {i}" if i < MAX_LEGEND_ROBOTS else None
        ax.plot(pos[:, i, 0], pos[:, i, 1], color=colors[i], linewidth=1.4, zorder=4.5, label=label)
        ax.plot(*pos[0, i], marker="o", markerfacecolor="white", markeredgecolor=colors[i], markersize=7,
                markeredgewidth=1.5, linestyle="none", zorder=6)
        ax.plot(*pos[-1, i], marker="s", color=colors[i], markeredgecolor="k", markersize=6,
                markeredgewidth=0.6, linestyle="none", zorder=6)
    centroid = pos.mean(axis=1)
    ax.plot(centroid[:, 0], centroid[:, 1], color="k", linestyle="--", linewidth=0.8, alpha=0.6, zorder=4,
            label="centroid")
    # marker legend entries without data
    ax.plot([], [], marker="o", markerfacecolor="white", markeredgecolor="k", linestyle="none", label="start")
    ax.plot([], [], marker="s", color="0.5", markeredgecolor="k", linestyle="none", label="end")
    style_map_axes(ax, bounds)
    _legend_below(ax, ncol=6)


def _legend_below(ax: Axes, ncol: int) -> None:
    """Legend under a map panel, so that it never hides the scene."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=ncol, fontsize=8, frameon=False,
              handlelength=1.8, columnspacing=1.2)


def _style_time_axes(ax: Axes, ylabel: str, title: str) -> None:
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.5)


def _centroid_error(traj: Trajectory) -> np.ndarray:
    """(T, 2) centroid − centroid reference."""
    return np.asarray(traj.centroid - np.asarray(traj.centroid_reference, dtype=float))


def _finish(fig: Figure, path: str | Path, title: str, dpi: int) -> Path:
    if title:
        fig.suptitle(title, fontsize=13)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight", pad_inches=0.15)
    return out


def plot_run(scene: SceneDrawing, traj: Trajectory, path: str | Path, snapshots: int = 5,
             dpi: int = 110) -> Path:
    """Thesis Fig. 5.1 style overview of one episode, written as a PNG.

    (a) robot paths with obstacles at their final position, safe-distance outlines, goal and
    formation snapshots; (b) formation error e_f(t); (c) centroid error and its x/y components.

    Args:
        scene: what to draw besides the trajectory.
        traj: the logged episode.
        path: output file (parent folders are created).
        snapshots: number of times at which the formation shape is drawn.
        dpi: resolution of the PNG.

    Returns:
        The path written.
    """
    t = np.asarray(traj.t, dtype=float)
    fig = Figure(figsize=(14.5, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.3, 1.0])
    ax_map = fig.add_subplot(grid[:, 0])
    ax_ef = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[1, 1], sharex=ax_ef)

    _draw_paths(ax_map, scene, traj, snapshots)
    ax_map.set_title("(a) trajectories", fontsize=10)

    ef = np.asarray(traj.formation_error, dtype=float)
    ax_ef.plot(t, ef, color="tab:blue", linewidth=1.3, label=r"$e_f(t)$")
    if len(ef) and np.isfinite(ef).any():
        k = int(np.nanargmax(ef))
        ax_ef.plot(t[k], ef[k], marker="v", color="tab:red", linestyle="none",
                   label=f"max {ef[k]:.3g} m at t={t[k]:.1f} s")
        ax_ef.axhline(ef[-1], color="0.5", linewidth=0.7, linestyle=":", label=f"final {ef[-1]:.3g} m")
    ax_ef.set_ylim(bottom=0.0)
    _style_time_axes(ax_ef, r"formation error $e_f$ [m]", "(b) formation error")
    ax_ef.legend(loc="upper right", fontsize=8)

    err = _centroid_error(traj)
    ax_c.plot(t, np.linalg.norm(err, axis=1), color="k", linewidth=1.4, label=r"$\|c - c_{ref}\|$")
    ax_c.plot(t, err[:, 0], color="tab:orange", linewidth=1.0, label="x error")
    ax_c.plot(t, err[:, 1], color="tab:cyan", linewidth=1.0, label="y error")
    ax_c.axhline(0.0, color="0.4", linewidth=0.6)
    if scene.goal_tolerance > 0:
        ax_c.axhline(scene.goal_tolerance, color="tab:green", linewidth=0.8, linestyle="--",
                     label=f"goal tolerance ({scene.goal_tolerance:g} m)")
    _style_time_axes(ax_c, "centroid error [m]", "(c) centroid error (centroid − reference)")
    ax_c.legend(loc="best", fontsize=8)
    if len(t):
        ax_c.set_xlim(float(t[0]), float(t[-1]))

    return _finish(fig, path, scene.title or "Formation run", dpi)


def plot_distance_errors(scene: SceneDrawing, traj: Trajectory, path: str | Path,
                         planned_path: np.ndarray | None = None, dpi: int = 110) -> Path:
    """Thesis Figs. 5.2–5.5 style 4-panel figure of one episode, written as a PNG.

    (a) robot paths; (b) |‖p_j − p_0‖ − ‖p*_j − p*_0‖| over time for every j ≠ 0;
    (c) planned path: the centroid reference, the optional ``planned_path`` (P, 2), waypoints and
    the centroid actually driven; (d) centroid x and y error (centroid − reference) over time.

    Returns:
        The path written.
    """
    t = np.asarray(traj.t, dtype=float)
    pos = np.asarray(traj.positions, dtype=float)
    n = pos.shape[1]
    colors = robot_colors(n)
    fig = Figure(figsize=(13.0, 10.5), layout="constrained")
    axes = fig.subplots(2, 2)
    ax_map, ax_d, ax_plan, ax_c = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]

    _draw_paths(ax_map, scene, traj, snapshots=3)
    ax_map.set_title("(a) traversed paths", fontsize=10)

    derr = distance_errors(scene, pos)
    for j in range(1, n):
        rmse = float(np.sqrt(np.nanmean(derr[:, j - 1] ** 2))) if len(derr) else float("nan")
        ax_d.plot(t, derr[:, j - 1], color=colors[j], linewidth=1.1,
                  label=f"robot {j} (RMSE {rmse:.3g} m)" if j <= MAX_LEGEND_ROBOTS else None)
    ax_d.set_ylim(bottom=0.0)
    _style_time_axes(ax_d, r"$|\,\|p_j - p_0\| - \|p^*_j - p^*_0\|\,|$ [m]",
                     "(b) error of distance to robot 0")
    if n > 1:
        ax_d.legend(loc="upper right", fontsize=8)

    bounds = scene_bounds(scene, pos, traj.obstacle_offsets)
    draw_obstacles_final(ax_plan, scene, traj.obstacle_offsets)
    draw_goal(ax_plan, scene)
    ref = np.asarray(traj.centroid_reference, dtype=float)
    ax_plan.plot(ref[:, 0], ref[:, 1], color="tab:blue", linewidth=1.6, label="centroid reference")
    if planned_path is not None and len(planned_path):
        pp = np.asarray(planned_path, dtype=float).reshape(-1, 2)
        ax_plan.plot(pp[:, 0], pp[:, 1], color="tab:orange", linewidth=1.4, linestyle="-.",
                     label="planned path", zorder=4)
    centroid = traj.centroid
    ax_plan.plot(centroid[:, 0], centroid[:, 1], color="k", linewidth=0.9, linestyle="--", alpha=0.7,
                 label="centroid driven")
    if len(centroid):
        ax_plan.plot(*centroid[0], marker="o", markerfacecolor="white", markeredgecolor="k",
                     linestyle="none", label="centroid start")
    style_map_axes(ax_plan, bounds)
    ax_plan.set_title("(c) planned path", fontsize=10)
    _legend_below(ax_plan, ncol=4)

    err = _centroid_error(traj)
    ax_c.plot(t, err[:, 0], color="tab:orange", linewidth=1.2, label="x error")
    ax_c.plot(t, err[:, 1], color="tab:cyan", linewidth=1.2, label="y error")
    ax_c.axhline(0.0, color="0.4", linewidth=0.6)
    _style_time_axes(ax_c, "centroid error [m]", "(d) centroid x/y error (centroid − reference)")
    ax_c.legend(loc="best", fontsize=8)
    if len(t):
        ax_c.set_xlim(float(t[0]), float(t[-1]))
        ax_d.set_xlim(float(t[0]), float(t[-1]))

    return _finish(fig, path, scene.title or "Distance errors", dpi)
