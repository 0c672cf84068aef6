"""The clearance of one episode over time with the safety filter's margin (issue 13, docs/safety.md).

:func:`clearances` measures, at every logged sample, the least gap between a robot's body and an
obstacle's surface and between two robots' bodies; :func:`plot_clearance` draws both against the
barrier's margin (``controller.safety.margin`` plus the actuator profile's allowance): the filter
keeps every gap above that line while its QP is feasible, and a gap below 0 is a collision.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.path import Path as MplPath

from omniform.simulation.trajectory import Trajectory
from omniform.viz.scene import ObstacleDrawing, SceneDrawing

__all__ = ["clearances", "plot_clearance"]


def _segments_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) least distance (m) from points p (N, 2) to the segments a[k]–b[k] (each (S, 2))."""
    ab = b - a  # (S, 2)
    ap = p[:, None, :] - a[None, :, :]  # (N, S, 2)
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    s = np.clip(np.sum(ap * ab[None], axis=2) / den[None], 0.0, 1.0)
    d = ap - s[..., None] * ab[None]
    return np.asarray(np.sqrt(np.sum(d * d, axis=2)).min(axis=1))


def _surface_distance(obs: ObstacleDrawing, p: np.ndarray) -> np.ndarray:
    """(N,) signed distance (m) from points p (N, 2) to the obstacle's surface, < 0 inside."""
    pts = obs.points
    if obs.kind == "circle":
        return np.asarray(np.hypot(*(p - pts[0]).T) - obs.radius)
    if obs.kind == "segment":
        return _segments_distance(p, pts[:1], pts[1:2])
    d = _segments_distance(p, pts, np.roll(pts, -1, axis=0))
    inside = MplPath(pts).contains_points(p)
    return np.where(inside, -d, d)


def clearances(scene: SceneDrawing, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(obstacle, robots): the least body–surface gap to any obstacle (T,) and the least
    body–body gap between two robots (T,) at every sample (m); +inf where there is nothing to
    measure (no obstacle, one robot). Moving obstacles are placed by ``traj.obstacle_offsets``."""
    pos = np.asarray(traj.positions, dtype=float)  # (T, N, 2)
    t_len, n = pos.shape[:2]
    r = float(scene.robot_radius)
    offsets = np.asarray(traj.obstacle_offsets, dtype=float).reshape(t_len, -1, 2)
    obstacle = np.full(t_len, np.inf)
    for k, obs in enumerate(scene.obstacles):
        for step in range(t_len):
            moved = obs.translated(offsets[step, k]) if k < offsets.shape[1] else obs
            obstacle[step] = min(obstacle[step], float(_surface_distance(moved, pos[step]).min()) - r)
    robots = np.full(t_len, np.inf)
    if n > 1:
        diff = pos[:, :, None, :] - pos[:, None, :, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        iu = np.triu_indices(n, 1)
        robots = dist[:, iu[0], iu[1]].min(axis=1) - 2.0 * r
    return obstacle, robots


def plot_clearance(scene: SceneDrawing, traj: Trajectory, path: str | Path, margin: float | None = None,
                   dpi: int = 110) -> Path:
    """The least obstacle and robot–robot gaps of one episode over time, written as a PNG.

    Args:
        scene: the obstacles (and body radius) the gaps are measured to.
        traj: the logged episode.
        path: output file (parent folders are created).
        margin: the safety filter's margin (m), drawn as a dashed line; None when the filter was off.
        dpi: resolution of the PNG.

    Returns:
        The path written.
    """
    t = np.asarray(traj.t, dtype=float)
    obstacle, robots = clearances(scene, traj)
    fig = Figure(figsize=(10.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    if np.isfinite(obstacle).any():
        ax.plot(t, obstacle, color="tab:red", linewidth=1.4, label="least robot–obstacle gap")
    if np.isfinite(robots).any():
        ax.plot(t, robots, color="tab:blue", linewidth=1.4, label="least robot–robot gap")
    ax.axhline(0.0, color="k", linewidth=1.0, label="contact")
    if margin is not None:
        ax.axhline(margin, color="tab:green", linestyle="--", linewidth=1.2,
                   label=f"safety filter margin ({margin * 100:.1f} cm)")
    finite = np.concatenate([obstacle[np.isfinite(obstacle)], robots[np.isfinite(robots)], [0.0]])
    top = float(np.percentile(finite, 95)) if finite.size > 1 else 1.0
    ax.set_ylim(min(-0.05, float(finite.min()) - 0.05), max(top, (margin or 0.0) * 4, 0.5))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("gap between surfaces [m]")
    ax.set_title(scene.title or "clearance over time", fontsize=11)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="upper right", fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight", pad_inches=0.15)
    return out
