"""The clearance figure: gaps measured against hand-computed values, and a real PNG written."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
from tests.viz.conftest import make_trajectory

from omniform.simulation.trajectory import Trajectory
from omniform.viz.clearance import clearances, plot_clearance
from omniform.viz.scene import ObstacleDrawing, SceneDrawing


def _scene(obstacles: tuple[ObstacleDrawing, ...]) -> SceneDrawing:
    return SceneDrawing(
        obstacles=obstacles, safe_distance=0.5, goal=np.array([10.0, 0.0]), waypoints=np.zeros((0, 2)),
        goal_tolerance=0.2, robot_radius=0.1, edges=np.array([[0, 1]]),
        desired=np.array([[0.0, 0.0], [0.0, 1.0]]), title="two robots",
    )


def test_gaps_to_every_obstacle_kind_and_between_robots() -> None:
    scene = _scene((
        ObstacleDrawing("circle", np.array([[3.0, 0.0]]), radius=0.5, moving=True),
        ObstacleDrawing("segment", np.array([[-5.0, -2.0], [5.0, -2.0]])),
        ObstacleDrawing("polygon", np.array([[-1.0, 3.0], [1.0, 3.0], [1.0, 4.0], [-1.0, 4.0]])),
    ))
    # two samples: robot 0 at the origin, robot 1 at (0, 1.5) then inside the square (0, 3.2)
    pos = np.array([[[0.0, 0.0], [0.0, 1.5]], [[0.0, 0.0], [0.0, 3.2]]])
    offsets = np.zeros((2, 3, 2))
    offsets[1, 0] = [-2.0, 0.0]  # the circle moved to (1, 0): its surface 0.5 m from robot 0
    z = np.zeros((2, 2, 2))
    traj = Trajectory(t=np.array([0.0, 1.0]), positions=pos, velocities=z, commands=z, zeta=z,
                      wheel_speeds=np.zeros((2, 2, 4)), centroid_reference=np.zeros((2, 2)),
                      obstacle_offsets=offsets, formation_error=np.zeros(2))
    obstacle, robots = clearances(scene, traj)
    # t=0: circle 3 − 0.5 = 2.5, segment 2.0, square 3 − 1.5 = 1.5 from robot 1 → 1.5 − 0.1
    # t=1: circle 1 − 0.5 = 0.5, robot 1 0.2 m inside the square → −0.2 − 0.1
    np.testing.assert_allclose(obstacle, [1.4, -0.3], atol=1e-12)
    np.testing.assert_allclose(robots, [1.5 - 0.2, 3.2 - 0.2], atol=1e-12)


def test_plot_clearance_writes_a_png(tmp_path: Path) -> None:
    from tests.viz.conftest import make_scene

    out = plot_clearance(make_scene(), make_trajectory(), tmp_path / "sub" / "clearance.png", margin=0.05)
    assert out == tmp_path / "sub" / "clearance.png" and out.stat().st_size > 10_000
    image = mpimg.imread(out)
    assert image.ndim == 3 and image.shape[1] > image.shape[0] > 300
    without = mpimg.imread(plot_clearance(make_scene(), make_trajectory(), tmp_path / "off.png"))
    assert image.shape == without.shape and np.any(image != without)  # the margin line is drawn
