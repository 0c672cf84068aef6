"""Figure of a ``trapped`` episode: the formation split around an obstacle while ζ winds up."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from omniform.simulation.trajectory import Trajectory
from omniform.viz._draw import draw_formation, draw_goal, draw_obstacles_final, robot_colors, style_map_axes
from omniform.viz.scene import SceneDrawing, scene_bounds

__all__ = ["plot_trapped"]


def plot_trapped(
    scene: SceneDrawing,
    traj: Trajectory,
    path: str | Path,
    split: tuple[int, int] | None = None,
    dpi: int = 110,
) -> Path:
    """Three panels of one episode, written as a PNG.

    (a) the robots' paths over the obstacles and their safe outlines, the formation at its start
    and at its end, the end's ``split`` edge (the two robots either side of an obstacle) in red;
    (b) ‖ζ_i‖ over time: the diffused avoidance state, which in a trap grows without bound;
    (c) the centroid's distance to its reference and the formation error e_f over time.

    Args:
        scene: what to draw besides the trajectory.
        traj: the logged episode.
        path: output file (parent folders are created).
        split: the robot pair drawn in red, or None.
        dpi: resolution of the PNG.

    Returns:
        The path written.
    """
    t = np.asarray(traj.t, dtype=float)
    pos = np.asarray(traj.positions, dtype=float)
    n = pos.shape[1]
    colors = robot_colors(n)
    fig = Figure(figsize=(13.0, 6.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.1, 1.0])
    ax_map = fig.add_subplot(grid[:, 0])
    ax_z = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[1, 1], sharex=ax_z)

    draw_obstacles_final(ax_map, scene, traj.obstacle_offsets)
    draw_goal(ax_map, scene)
    for i in range(n):
        ax_map.plot(pos[:, i, 0], pos[:, i, 1], color=colors[i], linewidth=1.2, label=f"robot {i}")
    draw_formation(ax_map, scene, pos[0], colors, alpha=0.5)
    draw_formation(ax_map, scene, pos[-1], colors, alpha=0.95, marker_size=6.0)
    if split is not None:
        i, j = split
        ax_map.plot(pos[-1, [i, j], 0], pos[-1, [i, j], 1], color="tab:red", linewidth=2.2, zorder=5.5,
                    label=f"robots {i} and {j} at t = {t[-1]:.0f} s")
    style_map_axes(ax_map, scene_bounds(scene, pos, traj.obstacle_offsets))
    ax_map.set_title("(a) paths; formation at the start and at the end", fontsize=10)
    ax_map.legend(loc="upper left", fontsize=8)

    zeta = np.linalg.norm(np.asarray(traj.zeta, dtype=float), axis=-1)
    for i in range(n):
        ax_z.plot(t, zeta[:, i], color=colors[i], linewidth=1.1)
    ax_z.set_ylabel(r"$\|\zeta_i\|$ [m/s]")
    ax_z.set_title(r"(b) diffused avoidance state $\zeta_i$ (eq. 3.9)", fontsize=10)
    ax_z.grid(True, linewidth=0.4, alpha=0.5)

    err = np.linalg.norm(traj.centroid - np.asarray(traj.centroid_reference, dtype=float), axis=1)
    ax_c.plot(t, err, color="k", linewidth=1.3, label="centroid to its reference")
    ax_c.plot(t, np.asarray(traj.formation_error, dtype=float), color="tab:blue", linewidth=1.0,
              label=r"formation error $e_f$")
    ax_c.set_xlabel("time t [s]")
    ax_c.set_ylabel("[m]")
    ax_c.set_ylim(bottom=0.0)
    ax_c.set_title("(c) progress to the goal and formation error", fontsize=10)
    ax_c.grid(True, linewidth=0.4, alpha=0.5)
    ax_c.legend(loc="upper right", fontsize=8)
    if len(t):
        ax_c.set_xlim(float(t[0]), float(t[-1]))
    if scene.title:
        fig.suptitle(scene.title, fontsize=12)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
