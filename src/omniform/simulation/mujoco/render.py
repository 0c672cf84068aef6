"""Headless pictures of a MuJoCo run: frames from a top or chase camera, and an MP4 of an episode.

Rendering uses MuJoCo's offscreen :class:`mujoco.Renderer` with EGL (``MUJOCO_GL=egl``, set by
:mod:`omniform.simulation.mujoco` unless the user chose another, e.g. ``osmesa``); on Debian the
libraries come from ``libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0`` (``make setup`` installs
them). A video replays a logged :class:`~omniform.simulation.trajectory.Trajectory` in the model:
robots at their logged poses, moving obstacles at their logged offsets, the goal disc and waypoint
markers on the floor, and a payload resting on the robots at their support pose.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from omniform.simulation.mujoco.model import MujocoScene, build_scene, scene_extent
from omniform.simulation.mujoco.payload import payload_qpos, rest_pose

__all__ = ["SceneRenderer", "write_video"]


class SceneRenderer:
    """Offscreen frames of a scene.

    Args:
        scenario: the scenario (its ``mujoco`` section sets the camera and the frame size).
        scene: the compiled scene; built from ``scenario`` when omitted.

    Raises:
        RuntimeError: no OpenGL context could be made (with a hint which libraries to install).
    """

    def __init__(self, scenario: Any, scene: MujocoScene | None = None):
        self.scenario = scenario
        self.scene = build_scene(scenario) if scene is None else scene
        w, h = (int(x) for x in scenario.mujoco.video_size)
        try:
            self.renderer = mujoco.Renderer(self.scene.model, height=h, width=w)
        except Exception as exc:  # the GL backends raise assorted types
            raise RuntimeError(
                f"MuJoCo cannot render offscreen ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl before "
                "mujoco is first imported and install the EGL libraries (Debian: libegl1 libegl-mesa0 "
                "libgl1-mesa-dri libopengl0, `make setup`), or use MUJOCO_GL=osmesa with libosmesa6"
            ) from None
        self.data = mujoco.MjData(self.scene.model)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        lo, hi = scene_extent(scenario, np.asarray(scenario.robots.start, dtype=float))
        self._centre = (lo + hi) / 2
        fovy = math.radians(float(self.scene.model.vis.global_.fovy))
        aspect = w / h
        half = max((hi[1] - lo[1]) / 2, (hi[0] - lo[0]) / 2 / aspect)
        self._top_distance = half / math.tan(fovy / 2)
        self.mode = str(scenario.mujoco.camera)
        self._plate = -1
        if getattr(scenario, "payload", None) is not None:
            jnt = mujoco.mj_name2id(self.scene.model, mujoco.mjtObj.mjOBJ_JOINT, "payload")
            self._plate = int(self.scene.model.jnt_qposadr[jnt])

    def close(self) -> None:
        self.renderer.close()

    def _aim(self, centroid: np.ndarray) -> None:
        cam = self.camera
        if self.mode == "top":
            cam.lookat[:] = (self._centre[0], self._centre[1], 0.0)
            cam.distance = self._top_distance
            cam.elevation = -90.0
            cam.azimuth = 90.0  # +x to the right, +y up in the picture
        else:
            cam.lookat[:] = (centroid[0], centroid[1], 0.0)
            cam.distance = 6.0
            cam.elevation = -40.0
            cam.azimuth = 90.0

    def frame(self, positions: np.ndarray, yaw: np.ndarray | None = None,
              offsets: np.ndarray | None = None) -> np.ndarray:
        """(height, width, 3) uint8 picture with robots at ``positions`` (N, 2), headings ``yaw`` (N,)
        and moving obstacles displaced by ``offsets`` (K, 2)."""
        sc = self.scene
        d = self.data
        p = np.asarray(positions, dtype=float).reshape(-1, 2)
        for i in range(sc.n_robots):
            qx, qy, qw = sc.qpos[i]
            d.qpos[qx], d.qpos[qy] = p[i]
            d.qpos[qw] = 0.0 if yaw is None else float(yaw[i])
        if self._plate >= 0:
            # the trajectory logs the robots only: the payload is drawn where it rests on them
            # (the support pose of the 2D check), not at the simulated body's pose
            d.qpos[self._plate : self._plate + 7] = payload_qpos(rest_pose(self.scenario, p))
        if offsets is not None:
            for k in np.flatnonzero(sc.mocap >= 0):
                d.mocap_pos[sc.mocap[k], :2] = sc.references[k, :2] + offsets[k]
        mujoco.mj_kinematics(sc.model, d)
        self._aim(p.mean(axis=0))
        self.renderer.update_scene(d, camera=self.camera)
        return self.renderer.render().copy()


def write_video(scenario: Any, traj: Any, path: str | Path, progress: bool = False) -> Path:
    """An MP4 of one logged episode, one frame per logged sample at ``mujoco.video_fps``.

    Args:
        scenario: the scenario the episode ran.
        traj: its :class:`~omniform.simulation.trajectory.Trajectory` (``yaw`` is used when it has one).
        path: output file (``.mp4``).
    """
    import imageio.v2 as iio2
    from tqdm import tqdm

    out = Path(path)
    rend = SceneRenderer(scenario)
    yaw = getattr(traj, "yaw", None)
    fps = float(scenario.mujoco.video_fps)
    dt_log = float(traj.t[1] - traj.t[0]) if len(traj.t) > 1 else 1.0 / fps
    # one frame per 1/fps s of simulation time, played at fps (real time)
    every = max(1, round(1.0 / (fps * dt_log)))
    idx = np.arange(0, len(traj.t), every)
    try:
        with iio2.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=16) as writer:
            for k in tqdm(idx, desc="video", unit="frame", disable=not progress):
                img = rend.frame(traj.positions[k], None if yaw is None else yaw[k], traj.obstacle_offsets[k])
                writer.append_data(img)  # type: ignore[attr-defined]
    finally:
        rend.close()
    return out
