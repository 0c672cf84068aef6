"""A synthetic scene and trajectory built by hand for the viz tests."""

from __future__ import annotations

import os

import numpy as np
import pytest

from omniform.simulation.trajectory import Trajectory
from omniform.viz.scene import ObstacleDrawing, SceneDrawing

# figures must be made headless
os.environ.pop("DISPLAY", None)
os.environ.pop("WAYLAND_DISPLAY", None)

N_SAMPLES = 120
MOVING_VELOCITY = np.array([0.0, -0.12])


def make_scene() -> SceneDrawing:
    obstacles = (
        ObstacleDrawing("circle", np.array([[3.0, 1.6]]), radius=0.5),
        # an L-shaped (non-convex) polygon
        ObstacleDrawing("polygon", np.array([[5.5, -3.0], [7.5, -3.0], [7.5, -2.2], [6.3, -2.2],
                                             [6.3, -1.4], [5.5, -1.4]])),
        ObstacleDrawing("segment", np.array([[-1.0, -4.0], [11.0, -4.0]])),
        ObstacleDrawing("circle", np.array([[8.5, 4.0]]), radius=0.35, moving=True),
    )
    return SceneDrawing(
        obstacles=obstacles,
        safe_distance=0.5,
        goal=np.array([10.0, 0.0]),
        waypoints=np.array([[5.0, 0.5], [10.0, 0.0]]),
        goal_tolerance=0.2,
        robot_radius=0.1,
        edges=np.array([[0, 1], [0, 2], [1, 3], [2, 3]]),
        desired=np.array([[0.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [-1.0, 1.0]]),
        title="synthetic square formation",
    )


def make_trajectory(n_samples: int = N_SAMPLES) -> Trajectory:
    scene = make_scene()
    t = np.linspace(0.0, 40.0, n_samples)
    s = np.clip(t / 34.0, 0.0, 1.0)
    smooth = s * s * (3.0 - 2.0 * s)
    centre = np.stack([-0.5 + 10.5 * smooth, -0.5 + 1.0 * np.sin(np.pi * smooth) ** 2 * 0.4 + 0.5 * smooth],
                      axis=1)
    shape = scene.desired - scene.desired.mean(axis=0)
    bump = np.exp(-(((t - 12.0) / 3.0) ** 2))  # deformation while passing the circle
    deform = np.zeros((n_samples, 4, 2))
    deform[:, 1, 1] = -0.4 * bump
    deform[:, 1, 0] = 0.2 * bump
    positions = centre[:, None, :] + shape[None, :, :] + deform
    velocities = np.gradient(positions, t, axis=0)
    rel = positions - positions[:, :1]
    rel_des = scene.desired - scene.desired[:1]
    edge_err = [(rel[:, j] - rel[:, i]) - (rel_des[j] - rel_des[i]) for i, j in scene.edges]
    formation_error = np.sqrt(np.mean([np.sum(e**2, axis=1) for e in edge_err], axis=0))
    offsets = np.zeros((n_samples, len(scene.obstacles), 2))
    offsets[:, 3, :] = t[:, None] * MOVING_VELOCITY[None, :]
    reference = np.stack([np.interp(t, [0, 20, 40], [-0.5, 5.0, 10.0]),
                          np.interp(t, [0, 20, 40], [0.0, 0.5, 0.0])], axis=1)
    return Trajectory(
        t=t,
        positions=positions,
        velocities=velocities,
        commands=velocities.copy(),
        zeta=np.zeros_like(positions),
        wheel_speeds=np.zeros((n_samples, 4, 4)),
        centroid_reference=reference,
        obstacle_offsets=offsets,
        formation_error=formation_error,
    )


@pytest.fixture
def scene() -> SceneDrawing:
    return make_scene()


@pytest.fixture
def traj() -> Trajectory:
    return make_trajectory()
