"""Headless rendering: frames that show the scene, and the MP4 of an episode."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np

from omniform.config import load_scenario
from omniform.simulation.mujoco.render import SceneRenderer, write_video
from omniform.simulation.trajectory import Trajectory


def _mask(img, kind):
    """Pixels of a colour family (lit colours vary with the light, hues do not)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    if kind == "green":  # the goal disc
        return (g > r + 40) & (g > b + 40)
    if kind == "orange":  # robot 0
        return (r > g + 40) & (r > b + 80)
    return (b > r + 40) & (b > g + 30)  # "blue": static obstacles (and robot 1)


def test_a_top_view_frame_shows_robots_obstacles_and_the_goal():
    s = load_scenario("thesis-numerical", ["backend=mujoco"])
    r = SceneRenderer(s)
    try:
        img = r.frame(np.asarray(s.robots.start, dtype=float))
        empty = r.frame(np.full((4, 2), 100.0))  # robots moved far out of view
    finally:
        r.close()
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert img.std() > 10  # not blank
    assert _mask(empty, "green").sum() > 20  # without robots (robot 2 is green too)
    robot0 = _mask(img, "orange")
    assert robot0.sum() > 30 and _mask(empty, "orange").sum() == 0
    # two obstacles of radius 0.75 m are large blue discs: more blue than the robots alone
    assert _mask(img, "blue").sum() > 10 * robot0.sum()
    # robot 0 starts at (5, 10), right of robot 2 at (2, 10) and above the goal: upper right half
    ys, xs = np.nonzero(robot0)
    assert xs.mean() > img.shape[1] / 2 and ys.mean() < img.shape[0] / 2
    gy, gx = np.nonzero(_mask(empty, "green"))
    assert gy.mean() > img.shape[0] * 0.75 and gx.mean() < xs.mean()


def test_write_video_makes_an_mp4_with_one_frame_per_video_period(tmp_path):
    s = load_scenario("moving-crossing", ["backend=mujoco", "mujoco.video_size=[320, 240]",
                                          "mujoco.video_fps=10"])
    t = np.arange(0, 3.0, 0.1)
    p0 = np.asarray(s.robots.start, dtype=float)
    pos = p0[None] + t[:, None, None] * np.array([0.5, 0.0])
    n, T = s.n_robots, len(t)
    traj = Trajectory(t=t, positions=pos, velocities=np.zeros_like(pos), commands=np.zeros_like(pos),
                      zeta=np.zeros_like(pos), wheel_speeds=np.zeros((T, n, 4)),
                      centroid_reference=pos.mean(axis=1),
                      obstacle_offsets=t[:, None, None] * np.array([0, -0.4]),
                      formation_error=np.zeros(T))
    out = write_video(s, traj, tmp_path / "run.mp4")
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape == (T, 240, 320, 3)
    # the robots drive right: the picture changes from the first frame to the last
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5
