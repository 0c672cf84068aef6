"""The lidar by MuJoCo ray casting, with the 2D engine's range model and noise.

Every robot casts ``cfg.beams`` horizontal rays (``mujoco.mj_multiRay``) from its lidar, at the
middle of its shroud, against geom group 1 (obstacles, wall centre planes, the other robots'
shrouds), excluding its own body (so it never sees its own shroud). The beam angles, mount offset
and yaw follow :class:`omniform.perception.lidar.LidarConfig` (ROS ``LaserScan`` conventions): beam ``j`` at
``first_angle + j·angle_increment`` in the lidar frame, which is the body frame turned by
``mount_yaw``; the body's yaw is the simulated hinge angle.

The range model is the 2D engine's, draw for draw: the same counter-based hash of (episode seed,
scan step, robot, beam) decides dropouts and the Gaussian noise (``noise_sd_rel`` × range), so with
equal true ranges both engines report equal noisy ranges.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.simulation.mujoco.model import LIDAR_GROUPS, MujocoScene
from omniform.simulation.sensors.lidar import NORMAL_TABLE, measure_row

__all__ = ["RayLidar", "range_model"]


@njit(cache=True, nogil=True, error_model="numpy")
def _range_model_kernel(
    ranges: np.ndarray,
    min_range: float,
    max_range: float,
    noise_sd_rel: float,
    dropout: float,
    seeds: np.ndarray,
    step: np.uint64,
    normal_table: np.ndarray,
) -> None:
    # the 2D caster's range model (measure_row) on (B, N, beams) true ranges, in place
    B, N, _ = ranges.shape
    for b in range(B):
        for i in range(N):
            measure_row(ranges[b, i], seeds[b], step, i, min_range, max_range, noise_sd_rel, dropout,
                        normal_table)


def range_model(ranges: np.ndarray, cfg: LidarConfig, seeds: np.ndarray, step: int) -> np.ndarray:
    """Apply the lidar's range limits, dropouts and noise to true ranges, in place.

    Args:
        ranges: (B, N, beams) float64 true ranges in m (``inf`` = nothing hit).
        cfg: the lidar.
        seeds: (B,) per-episode noise seeds (as :func:`omniform.simulation.sensors.lidar.scan` takes them).
        step: the scan counter.

    Returns:
        ``ranges``, with ``inf`` for no return.
    """
    sd = np.ascontiguousarray(np.asarray(seeds).astype(np.uint64).reshape(-1))
    if ranges.ndim != 3 or sd.shape[0] != ranges.shape[0]:
        raise ValueError(f"ranges must be (B, N, beams) with B = {sd.shape[0]} seeds, got {ranges.shape}")
    _range_model_kernel(ranges, float(cfg.min_range), float(cfg.max_range), float(cfg.noise_sd_rel),
                        float(cfg.dropout), sd, np.uint64(step), NORMAL_TABLE)
    return ranges


class RayLidar:
    """Ray-cast scans of every robot of a :class:`MujocoScene`.

    Args:
        scene: the compiled scene.
        cfg: the lidar (beams, field of view, mount, range limits, noise).
    """

    def __init__(self, scene: MujocoScene, cfg: LidarConfig):
        self.scene = scene
        self.cfg = cfg
        self.angles = beam_angles(cfg, body_frame=True)
        self._vec = np.zeros((cfg.beams, 3))
        self._dist = np.zeros(cfg.beams)
        self._geom = np.zeros(cfg.beams, dtype=np.int32)
        self._pnt = np.zeros(3)

    def true_ranges(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """(N, beams) noise-free ranges of every robot in one episode (``inf`` = nothing hit).

        """
        sc = self.scene
        m = sc.model
        # geom poses of the current qpos and mocap positions (mj_step leaves them one step behind)
        mujoco.mj_kinematics(m, data)
        mx, my = (float(v) for v in self.cfg.mount_offset)
        for i in range(sc.n_robots):
            x, y, yaw = (float(data.qpos[a]) for a in sc.qpos[i])
            c, s = math.cos(yaw), math.sin(yaw)
            self._pnt[0] = x + c * mx - s * my
            self._pnt[1] = y + s * mx + c * my
            self._pnt[2] = sc.lidar_height
            a = self.angles + yaw
            self._vec[:, 0] = np.cos(a)
            self._vec[:, 1] = np.sin(a)
            mujoco.mj_multiRay(m, data, self._pnt, self._vec.reshape(-1), LIDAR_GROUPS, True,
                               int(sc.robot_bodies[i]), self._geom, self._dist, None, self.cfg.beams,
                               float(self.cfg.max_range))
            row = out[i]
            row[:] = self._dist
            row[self._geom < 0] = np.inf
        return out

    def scan(self, datas: list[mujoco.MjData], seeds: np.ndarray, step: int,
             out: np.ndarray | None = None) -> np.ndarray:
        """(B, N, beams) scans of every robot of every episode, with the range model applied.

        Args:
            datas: one ``MjData`` per episode.
            seeds: (B,) noise seeds; ``step``: the scan counter (see :func:`range_model`).
            out: optional (B, N, beams) float64 buffer.
        """
        B, N = len(datas), self.scene.n_robots
        res = np.empty((B, N, self.cfg.beams)) if out is None else out
        for b, d in enumerate(datas):
            self.true_ranges(d, res[b])
        return range_model(res, self.cfg, seeds, step)
