"""Lidar sensing in MuJoCo (``sensing.mode: lidar`` with ``backend: mujoco``).

Exactly the 2D engine's :class:`~omniform.simulation.sensors.lidar_sensing.LidarSensing` — scan
rate, perception library, tracking, motion compensation between scans, perception-quality scoring
— except where the ranges come from: MuJoCo ray casts
(:class:`~omniform.simulation.mujoco.lidar.RayLidar`) in the physics world the plant moves, with the
same range model and noise draws.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omniform.simulation.mujoco.lidar import RayLidar, range_model
from omniform.simulation.mujoco.plant import physics_for
from omniform.simulation.sensors.lidar_sensing import LidarSensing

__all__ = ["MujocoLidarSensing"]


class MujocoLidarSensing(LidarSensing):
    """:class:`LidarSensing` whose scans are cast in the run's :class:`MujocoPhysics`."""

    def __init__(self, setup: Any):
        super().__init__(setup)
        self.physics = physics_for(setup)
        self.rays = RayLidar(self.physics.scene, self.cfg)

    def _cast(self, truth: Any, idx: np.ndarray) -> np.ndarray:
        out = np.empty((len(idx), self.N, self.cfg.beams))
        for row, b in enumerate(idx):
            self.rays.true_ranges(self.physics.datas[int(b)], out[row])
        return range_model(out, self.cfg, self.seeds[idx], self.n_scans)
