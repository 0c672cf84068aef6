"""A logged episode: what figures, animations and the ``trajectories.npz`` file are made from."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np


@dataclass
class Trajectory:
    """One episode sampled every ``sim.log_every`` steps.

    Shapes use T samples, N robots and K obstacles (in scenario order).

    Attributes:
        t: (T,) time of each sample in s.
        positions: (T, N, 2) robot positions in m.
        velocities: (T, N, 2) velocity applied by the actuator model in m/s.
        commands: (T, N, 2) controller output u_i before the actuator model in m/s.
        zeta: (T, N, 2) diffusive avoidance state ζ_i (eq. 3.9).
        wheel_speeds: (T, N, 4) mecanum wheel speeds FL, FR, RL, RR in rad/s.
        centroid_reference: (T, 2) the point the centroid is steered to (goal or moving waypoint).
        obstacle_offsets: (T, K, 2) displacement of each obstacle from its scenario geometry in m.
        formation_error: (T,) e_f(t) of SPEC §5 in m.
        yaw: (T, N) robot headings in rad (all zero where the engine does not turn the robots).
        episode: index of the episode in its batch.
        seed: the episode's seed; rerunning that seed alone reproduces it exactly.
        planned_path: (P, 2) the global planner's path for the centroid in m (the last plan of the
            episode), or None when no planner ran. Drawn in panel (c) of thesis Figs. 5.2–5.5.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    commands: np.ndarray
    zeta: np.ndarray
    wheel_speeds: np.ndarray
    centroid_reference: np.ndarray
    obstacle_offsets: np.ndarray
    formation_error: np.ndarray
    yaw: np.ndarray | None = None
    episode: int = 0
    seed: int = 0
    planned_path: np.ndarray | None = None

    @property
    def centroid(self) -> np.ndarray:
        """(T, 2) true centroid of the robots."""
        return self.positions.mean(axis=1)

    def save_npz(self, path: str | Path) -> None:
        """Write every field to a compressed ``.npz`` file."""
        # an absent optional field is left out of the file (an object array would need pickle)
        present = [f.name for f in fields(self) if getattr(self, f.name) is not None]
        arrays = {name: np.asarray(getattr(self, name)) for name in present}
        np.savez_compressed(Path(path), **arrays)  # type: ignore[arg-type]

    @classmethod
    def load_npz(cls, path: str | Path) -> Trajectory:
        """Read a file written by :meth:`save_npz`."""
        with np.load(Path(path)) as data:
            kwargs = {f.name: data[f.name] for f in fields(cls) if f.name in data.files}
        kwargs["episode"] = int(kwargs["episode"])
        kwargs["seed"] = int(kwargs["seed"])
        return cls(**kwargs)


def formation_error(positions: np.ndarray, desired: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """e_f = sqrt(mean over edges ‖(p_j − p_i) − (p*_j − p*_i)‖²) (SPEC §5).

    Args:
        positions: (..., N, 2) robot positions.
        desired: (N, 2) desired positions.
        edges: (E, 2) graph edges.

    Returns:
        (...) formation error in m.
    """
    e = np.asarray(edges, dtype=int)
    p = np.asarray(positions, dtype=np.float64)
    dev = (p[..., e[:, 1], :] - p[..., e[:, 0], :]) - (desired[e[:, 1]] - desired[e[:, 0]])
    return np.sqrt(np.mean(np.sum(dev**2, axis=-1), axis=-1))
