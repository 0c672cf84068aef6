"""Animation of one episode as a GIF or MP4 (:func:`write_animation`)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import imageio.v2 as iio2
import imageio.v3 as iio3
import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from tqdm import tqdm

from omniform.simulation.trajectory import Trajectory
from omniform.viz._draw import (
    EDGE_COLOR,
    add_obstacle,
    add_safe_outline,
    draw_goal,
    robot_colors,
    style_map_axes,
)
from omniform.viz.scene import SceneDrawing, safe_outline, scene_bounds

__all__ = ["frame_indices", "write_animation"]

logger = logging.getLogger(__name__)

#: Frame edge in pixels; a multiple of 16 so that video encoders need no resizing.
FRAME_PIXELS = 640
#: Smallest drawn robot radius as a fraction of the view's span.
MIN_ROBOT_FRACTION = 0.012


def frame_indices(n_samples: int, max_frames: int) -> np.ndarray:
    """Indices of the samples turned into frames: all of them, or ``max_frames`` evenly spread."""
    if n_samples <= 0:
        return np.zeros(0, dtype=int)
    count = max(1, min(n_samples, int(max_frames)))
    if count == 1:
        return np.array([n_samples - 1])
    return np.unique(np.round(np.linspace(0, n_samples - 1, count)).astype(int))


def _frame_size(bounds: tuple[float, float, float, float]) -> tuple[int, int]:
    """(width, height) in pixels, both multiples of 16, following the aspect ratio of the view."""
    aspect = (bounds[3] - bounds[2]) / max(bounds[1] - bounds[0], 1e-9)
    height = round(float(np.clip(FRAME_PIXELS * aspect, FRAME_PIXELS / 2, FRAME_PIXELS * 1.5)) / 16.0) * 16
    return FRAME_PIXELS + 16 * 5, height + 16 * 5


def _ffmpeg_available() -> bool:
    try:
        import imageio_ffmpeg

        return Path(imageio_ffmpeg.get_ffmpeg_exe()).exists()
    except Exception:  # any failure to locate the binary means: no ffmpeg
        return False


class _FrameRenderer:
    """One figure reused for every frame; only the moving artists are updated."""

    def __init__(self, scene: SceneDrawing, traj: Trajectory, trail_seconds: float | None, dpi: int) -> None:
        self.scene = scene
        self.traj = traj
        self.t = np.asarray(traj.t, dtype=float)
        self.pos = np.asarray(traj.positions, dtype=float)
        self.offsets = np.asarray(traj.obstacle_offsets, dtype=float)
        self.ref = np.asarray(traj.centroid_reference, dtype=float)
        duration = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        self.trail_seconds = 0.15 * duration if trail_seconds is None else float(trail_seconds)

        bounds = scene_bounds(scene, self.pos, self.offsets)
        width, height = _frame_size(bounds)
        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        bottom, top = 70 / height, (40 if scene.title else 15) / height
        ax = self.fig.add_axes((70 / width, bottom, 1 - 85 / width, 1 - bottom - top))
        self.ax = ax
        style_map_axes(ax, bounds)
        if scene.title:
            ax.set_title(scene.title, fontsize=11)
        draw_goal(ax, scene, label=False)

        has_offsets = self.offsets.ndim == 3 and self.offsets.shape[1] >= len(scene.obstacles)
        self.moving: list[tuple[int, Patch | Line2D, Line2D | None, np.ndarray]] = []
        for j, obs in enumerate(scene.obstacles):
            moves = has_offsets and (obs.moving or float(np.ptp(self.offsets[:, j, :], axis=0).max()) > 1e-9)
            start = obs.translated(self.offsets[0, j]) if has_offsets else obs
            artist = add_obstacle(ax, start)
            base = safe_outline(obs, scene.safe_distance) if scene.safe_distance > 0 else np.zeros((0, 2))
            shift = self.offsets[0, j] if has_offsets else np.zeros(2)
            line = add_safe_outline(ax, base + shift) if len(base) else None
            if moves:
                self.moving.append((j, artist, line, base))

        n = self.pos.shape[1]
        colors = robot_colors(n)
        span = max(bounds[1] - bounds[0], bounds[3] - bounds[2])
        radius = max(scene.robot_radius, MIN_ROBOT_FRACTION * span)
        self.edges = [
            ax.plot([], [], color=EDGE_COLOR, linewidth=0.9, zorder=4)[0]
            for i, j in scene.edges if i < n and j < n
        ]
        self.edge_pairs = [(int(i), int(j)) for i, j in scene.edges if i < n and j < n]
        self.trails = [ax.plot([], [], color=colors[i], linewidth=1.3, alpha=0.8, zorder=4.5)[0]
                       for i in range(n)]
        self.robots = []
        for i in range(n):
            disc = Circle((0.0, 0.0), radius, facecolor=colors[i], edgecolor="k", linewidth=0.6, zorder=6)
            ax.add_patch(disc)
            self.robots.append(disc)
        (self.reference,) = ax.plot([], [], marker="+", color="tab:blue", markersize=10, markeredgewidth=1.5,
                                    linestyle="none", zorder=5.5)
        self.label = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=10,
                             bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.6", "alpha": 0.85},
                             zorder=8)
        self.fig.legend(
            handles=[
                Line2D([], [], marker="o", color=colors[0], markeredgecolor="k", linestyle="none",
                       label="robots"),
                Line2D([], [], color=EDGE_COLOR, label="formation edges"),
                Line2D([], [], marker="+", color="tab:blue", linestyle="none", label="centroid reference"),
                Line2D([], [], color="tab:red", linestyle="--", label="safe distance"),
                Line2D([], [], marker="*", color="tab:green", linestyle="none", markersize=10, label="goal"),
            ],
            loc="lower center", ncol=5, borderaxespad=0.2, fontsize=7.5, frameon=False, handlelength=1.5,
            columnspacing=1.0,
        )
        # blitting: everything static is drawn once; each frame redraws only the moving artists
        self.dynamic: list[Artist] = []
        for _, obstacle_artist, outline_line, _ in self.moving:
            self.dynamic.append(obstacle_artist)
            if outline_line is not None:
                self.dynamic.append(outline_line)
        self.dynamic += [*self.edges, *self.trails, *self.robots, self.reference, self.label]
        for dynamic in self.dynamic:
            dynamic.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def render(self, k: int) -> np.ndarray:
        """(H, W, 3) uint8 image of sample ``k``."""
        p = self.pos[k]
        for j, artist, line, base in self.moving:
            off = self.offsets[k, j]
            obs = self.scene.obstacles[j]
            if isinstance(artist, Circle):
                artist.set_center((float(obs.points[0, 0] + off[0]), float(obs.points[0, 1] + off[1])))
            elif isinstance(artist, Polygon):
                artist.set_xy(obs.points + off)
            elif isinstance(artist, Line2D):
                moved = obs.points + off
                artist.set_data(moved[:, 0], moved[:, 1])
            if line is not None:
                line.set_data(base[:, 0] + off[0], base[:, 1] + off[1])
        for line, (i, j) in zip(self.edges, self.edge_pairs, strict=True):
            line.set_data([p[i, 0], p[j, 0]], [p[i, 1], p[j, 1]])
        start = int(np.searchsorted(self.t, self.t[k] - self.trail_seconds))
        for i, trail in enumerate(self.trails):
            trail.set_data(self.pos[start : k + 1, i, 0], self.pos[start : k + 1, i, 1])
        for i, disc in enumerate(self.robots):
            disc.set_center((float(p[i, 0]), float(p[i, 1])))
        self.reference.set_data([self.ref[k, 0]], [self.ref[k, 1]])
        ef = float(self.traj.formation_error[k]) if len(self.traj.formation_error) > k else float("nan")
        self.label.set_text(f"t = {self.t[k]:6.2f} s   $e_f$ = {ef:.3f} m")
        self.canvas.restore_region(self.background)
        for dynamic in self.dynamic:
            self.ax.draw_artist(dynamic)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def frames(self, indices: np.ndarray, progress: bool) -> Iterator[np.ndarray]:
        bar = tqdm(indices, desc="animation", unit="frame", disable=not progress, leave=False)
        try:
            for k in bar:
                yield self.render(int(k))
        finally:
            bar.close()


def _write_gif(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    duration_ms = 1000.0 / fps
    writer: Any
    with iio3.imopen(path, "w", plugin="pillow", extension=".gif") as writer:
        for frame in frames:
            # quantise each frame on the way in: the plugin keeps frames until it closes
            writer.write(frame, is_batch=False, bits=8, duration=duration_ms, loop=0)


def _write_mp4(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    kwargs: dict[str, Any] = {"fps": fps, "codec": "libx264", "quality": 7, "macro_block_size": 16,
                              "pixelformat": "yuv420p"}
    writer: Any
    with iio2.get_writer(path, format="FFMPEG", mode="I", **kwargs) as writer:
        for frame in frames:
            writer.append_data(frame)


def write_animation(scene: SceneDrawing, traj: Trajectory, path: str | Path, fps: float = 20,
                    max_frames: int = 300, progress: bool = True, trail_seconds: float | None = None,
                    dpi: int = 100) -> Path:
    """Write an animation of one episode and return the file written.

    The file is an MP4 when ``path`` ends in ``.mp4`` (if ffmpeg is unavailable a GIF is written next to
    it instead, with a logged warning), otherwise a GIF. Frames show obstacles at their current
    position with safe-distance outlines, robots as discs, formation edges, a trail of recent
    positions, the centroid reference, the goal and the time. The trajectory is subsampled to at most
    ``max_frames`` frames.

    Args:
        scene: what to draw besides the trajectory.
        traj: the logged episode.
        path: output file (parent folders are created).
        fps: frames per second of the output.
        max_frames: upper bound on the number of frames.
        progress: show a tqdm progress bar on stderr.
        trail_seconds: length of the trail behind each robot; default 15 % of the episode.
        dpi: rendering resolution (the frame is about 720 pixels wide, its height follows the view).
    """
    if fps <= 0:
        raise ValueError("fps must be positive")
    if len(traj.t) == 0:
        raise ValueError("cannot animate an empty trajectory")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    indices = frame_indices(len(traj.t), max_frames)
    renderer = _FrameRenderer(scene, traj, trail_seconds, dpi)
    if out.suffix.lower() == ".mp4":
        if _ffmpeg_available():
            _write_mp4(out, renderer.frames(indices, progress), fps)
            return out
        out = out.with_suffix(".gif")
        logger.warning("ffmpeg is unavailable; writing a GIF to %s instead of an MP4", out)
    _write_gif(out, renderer.frames(indices, progress), fps)
    return out
