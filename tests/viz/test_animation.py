"""Animations: frame count, frames change over time, MP4 output and the GIF fallback."""

from __future__ import annotations

import logging
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from omniform.simulation.trajectory import Trajectory
from omniform.viz import animation
from omniform.viz.animation import frame_indices, write_animation
from omniform.viz.scene import SceneDrawing


def test_frame_indices() -> None:
    np.testing.assert_array_equal(frame_indices(5, 300), np.arange(5))
    idx = frame_indices(1000, 300)
    assert len(idx) == 300 and idx[0] == 0 and idx[-1] == 999 and np.all(np.diff(idx) > 0)
    assert len(frame_indices(301, 300)) == 300
    np.testing.assert_array_equal(frame_indices(10, 1), [9])


def test_gif_frames(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    out = write_animation(scene, traj, tmp_path / "run.gif", fps=10, max_frames=25, progress=False)
    assert out.suffix == ".gif" and out.stat().st_size > 10_000
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 25
    assert frames.shape[1] % 16 == 0 and frames.shape[2] % 16 == 0
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert np.abs(first - last).sum() > 0
    # consecutive frames differ too (robots move, the time label changes)
    assert all(np.any(frames[k] != frames[k + 1]) for k in range(len(frames) - 1))
    assert np.ptp(frames[0].reshape(-1, frames.shape[-1]), axis=0).max() > 100


def test_short_trajectory_uses_every_sample(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    k = 7
    short = Trajectory(**{name: getattr(traj, name)[:k] for name in (
        "t", "positions", "velocities", "commands", "zeta", "wheel_speeds", "centroid_reference",
        "obstacle_offsets", "formation_error")})
    out = write_animation(scene, short, tmp_path / "short.gif", max_frames=300, progress=False)
    assert iio.imread(out, index=None).shape[0] == k


def test_mp4(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    out = write_animation(scene, traj, tmp_path / "run.mp4", fps=20, max_frames=20, progress=True)
    assert out == tmp_path / "run.mp4"
    assert out.stat().st_size > 5_000
    assert out.read_bytes()[4:8] == b"ftyp"


def test_mp4_falls_back_to_gif(scene: SceneDrawing, traj: Trajectory, tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(animation, "_ffmpeg_available", lambda: False)
    with caplog.at_level(logging.WARNING, logger=animation.__name__):
        out = write_animation(scene, traj, tmp_path / "run.mp4", max_frames=5, progress=False)
    assert out == tmp_path / "run.gif" and out.is_file()
    assert "ffmpeg" in caplog.text


def test_invalid_arguments(scene: SceneDrawing, traj: Trajectory, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fps"):
        write_animation(scene, traj, tmp_path / "x.gif", fps=0)
