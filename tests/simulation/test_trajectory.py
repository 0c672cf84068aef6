"""Trajectory records: the optional planned path survives a save/load round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from omniform.simulation.trajectory import Trajectory


def _traj(planned: np.ndarray | None) -> Trajectory:
    t = np.arange(3) * 0.1
    pos = np.arange(3 * 2 * 2, dtype=float).reshape(3, 2, 2)
    return Trajectory(
        t=t,
        positions=pos,
        velocities=np.zeros_like(pos),
        commands=np.zeros_like(pos),
        zeta=np.zeros_like(pos),
        wheel_speeds=np.zeros((3, 2, 4)),
        centroid_reference=pos.mean(axis=1),
        obstacle_offsets=np.zeros((3, 0, 2)),
        formation_error=np.zeros(3),
        episode=4,
        seed=9,
        planned_path=planned,
    )


def test_planned_path_round_trip(tmp_path: Path) -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 2.0]])
    _traj(path).save_npz(tmp_path / "a.npz")
    back = Trajectory.load_npz(tmp_path / "a.npz")
    np.testing.assert_array_equal(back.planned_path, path)
    assert (back.episode, back.seed) == (4, 9)


def test_no_planned_path_loads_as_none(tmp_path: Path) -> None:
    _traj(None).save_npz(tmp_path / "b.npz")
    with np.load(tmp_path / "b.npz") as data:
        assert "planned_path" not in data.files
    back = Trajectory.load_npz(tmp_path / "b.npz")
    assert back.planned_path is None
    np.testing.assert_array_equal(back.positions, _traj(None).positions)
