"""Drawing pieces shared by the figures and the animation."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon

from omniform.viz.scene import ObstacleDrawing, SceneDrawing, safe_outline

OBSTACLE_FACE = "0.55"
OBSTACLE_EDGE = "0.25"
SAFE_COLOR = "tab:red"
GOAL_COLOR = "tab:green"
WAYPOINT_COLOR = "tab:purple"
EDGE_COLOR = "0.2"


def robot_colors(n: int) -> list[tuple[float, float, float, float]]:
    """One distinct colour per robot."""
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def obstacle_artist(obs: ObstacleDrawing, alpha: float = 1.0, zorder: float = 2.0) -> Patch | Line2D:
    """A filled grey patch (circle, polygon) or a thick grey line (segment)."""
    if obs.kind == "circle":
        return Circle(tuple(obs.points[0]), obs.radius, facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                      linewidth=0.8, alpha=alpha, zorder=zorder)
    if obs.kind == "polygon":
        return Polygon(obs.points, closed=True, facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                       linewidth=0.8, alpha=alpha, zorder=zorder)
    return Line2D(obs.points[:, 0], obs.points[:, 1], color=OBSTACLE_FACE, linewidth=3.5,
                  solid_capstyle="round", alpha=alpha, zorder=zorder)


def add_obstacle(ax: Axes, obs: ObstacleDrawing, alpha: float = 1.0, zorder: float = 2.0) -> Patch | Line2D:
    """Draw one obstacle on ``ax`` and return its artist."""
    artist = obstacle_artist(obs, alpha=alpha, zorder=zorder)
    if isinstance(artist, Line2D):
        ax.add_line(artist)
    else:
        ax.add_patch(artist)
    return artist


def add_safe_outline(ax: Axes, outline: np.ndarray, alpha: float = 0.8, label: str | None = None) -> Line2D:
    """Dashed line along a precomputed safe outline."""
    (line,) = ax.plot(outline[:, 0], outline[:, 1], linestyle="--", color=SAFE_COLOR, linewidth=0.9,
                      alpha=alpha, zorder=2.5, label=label)
    return line


def draw_obstacles_final(ax: Axes, scene: SceneDrawing, obstacle_offsets: np.ndarray) -> None:
    """Obstacles at their final position with their safe outlines; moving ones also faded at start + path."""
    offsets = np.asarray(obstacle_offsets, dtype=float)
    has_offsets = offsets.ndim == 3 and offsets.shape[1] >= len(scene.obstacles) and len(offsets) > 0
    first_safe = True
    first_path = True
    for j, obs in enumerate(scene.obstacles):
        start = obs.translated(offsets[0, j]) if has_offsets else obs
        final = obs.translated(offsets[-1, j]) if has_offsets else obs
        moved = has_offsets and float(np.ptp(offsets[:, j, :], axis=0).max()) > 1e-9
        if obs.moving or moved:
            add_obstacle(ax, start, alpha=0.25, zorder=1.5)
            path = obs.anchor + offsets[:, j, :]
            ax.plot(path[:, 0], path[:, 1], color=OBSTACLE_EDGE, linestyle=":", linewidth=1.2, zorder=1.6,
                    label="obstacle path" if first_path else None)
            ax.annotate("", xy=tuple(path[-1]), xytext=tuple(path[max(0, len(path) - 2)]),
                        arrowprops={"arrowstyle": "-|>", "color": OBSTACLE_EDGE, "lw": 1.0})
            first_path = False
        add_obstacle(ax, final)
        if scene.safe_distance > 0:
            add_safe_outline(ax, safe_outline(final, scene.safe_distance),
                             label=f"safe distance ({scene.safe_distance:g} m)" if first_safe else None)
            first_safe = False


def draw_goal(ax: Axes, scene: SceneDrawing, label: bool = True) -> None:
    """Goal star with its tolerance circle, and waypoints joined by a dotted line."""
    if scene.waypoints is not None and len(scene.waypoints):
        wp = scene.waypoints
        ax.plot(wp[:, 0], wp[:, 1], linestyle=":", color=WAYPOINT_COLOR, linewidth=1.0, marker="D",
                markersize=4, zorder=3, label="waypoints" if label else None)
    ax.add_patch(Circle(tuple(scene.goal), max(scene.goal_tolerance, 1e-3), facecolor=GOAL_COLOR, alpha=0.15,
                        edgecolor=GOAL_COLOR, linewidth=1.0, zorder=3))
    ax.plot(*scene.goal, marker="*", color=GOAL_COLOR, markersize=13, markeredgecolor="k",
            markeredgewidth=0.6, linestyle="none", zorder=6, label="goal" if label else None)


def draw_formation(ax: Axes, scene: SceneDrawing, positions: np.ndarray, colors: list, alpha: float = 0.7,
                   marker_size: float = 4.0) -> None:
    """Formation edges between robots at one time (positions (N, 2)) and a small dot per robot."""
    for i, j in scene.edges:
        if i < len(positions) and j < len(positions):
            ax.plot(positions[[i, j], 0], positions[[i, j], 1], color=EDGE_COLOR, linewidth=0.7,
                    alpha=alpha, zorder=4)
    ax.scatter(positions[:, 0], positions[:, 1], s=marker_size**2, c=colors[: len(positions)],
               edgecolors="k", linewidths=0.4, zorder=5, alpha=alpha)


def distance_errors(scene: SceneDrawing, positions: np.ndarray) -> np.ndarray:
    """(T, N−1): |‖p_j − p_0‖ − ‖p*_j − p*_0‖| for j = 1..N−1."""
    pos = np.asarray(positions, dtype=float)
    actual = np.linalg.norm(pos[:, 1:, :] - pos[:, :1, :], axis=-1)
    desired = np.linalg.norm(scene.desired[1:] - scene.desired[:1], axis=-1)
    return np.asarray(np.abs(actual - desired[None, :]))


def style_map_axes(ax: Axes, bounds: tuple[float, float, float, float]) -> None:
    """Equal aspect, limits, labels and a light grid for a map panel."""
    ax.set_xlim(bounds[0], bounds[1])
    ax.set_ylim(bounds[2], bounds[3])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, linewidth=0.4, alpha=0.5)
