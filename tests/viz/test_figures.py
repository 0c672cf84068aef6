"""Static figures are written headless and contain a real picture."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
import matplotlib.image as mpimg
import numpy as np

from omniform.simulation.trajectory import Trajectory
from omniform.viz.figures import plot_distance_errors, plot_run
from omniform.viz.scene import ObstacleDrawing, SceneDrawing


def _check_png(path: Path) -> np.ndarray:
    assert path.is_file()
    assert path.stat().st_size > 20_000
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.shape[0] > 400 and image.shape[1] > 600
    assert np.ptp(image[..., :3].reshape(-1, 3), axis=0).max() > 0.5
    return image


def test_headless_backend() -> None:
    assert "DISPLAY" not in os.environ
    assert matplotlib.get_backend().lower() == "agg"


def test_plot_run(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    out = plot_run(scene, traj, tmp_path / "sub" / "run.png")
    assert out == tmp_path / "sub" / "run.png"
    image = _check_png(out)
    assert image.shape[1] > image.shape[0]  # landscape, map on the left


def test_plot_distance_errors(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    planned = np.array([[-0.5, 0.0], [3.0, -0.2], [6.0, 0.6], [10.0, 0.0]])
    with_plan = _check_png(plot_distance_errors(scene, traj, tmp_path / "d1.png", planned_path=planned))
    without = _check_png(plot_distance_errors(scene, traj, tmp_path / "d2.png"))
    assert with_plan.shape == without.shape
    assert np.any(with_plan != without)  # the planned path is drawn


def test_static_scene_without_waypoints(traj: Trajectory, tmp_path: Path) -> None:
    """No waypoints, point robots, no safe distance and a single static obstacle still plot."""
    scene = SceneDrawing(
        obstacles=(ObstacleDrawing("circle", np.array([[3.0, 1.6]]), radius=0.5),),
        safe_distance=0.0, goal=np.array([10.0, 0.0]), waypoints=None, goal_tolerance=0.0,
        robot_radius=0.0, edges=np.array([[0, 1], [1, 2], [2, 3], [3, 0]]),
        desired=np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [-1.0, 1.0]]),
    )
    traj.obstacle_offsets = np.zeros((len(traj.t), 1, 2))
    _check_png(plot_run(scene, traj, tmp_path / "plain.png"))
