"""The part protocols of an episode: sensing → controller → plant, each built from a :class:`Setup`.

A backend (the stepped engine, MuJoCo, the ROS 2 bridge, a learning environment) never names a
concrete part: it asks the registry (:mod:`omniform.core.registry`) for the parts a scenario names.
Shapes as in :mod:`omniform.core.types`.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from omniform.core.types import GroundTruth, Observation, Odometry, RobotObservation


class Sensing(Protocol):
    """Produces every robot's local observation from the ground truth; may add per-episode entries
    to the run summary."""

    def observe(self, truth: GroundTruth) -> Observation: ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


class Controller(Protocol):
    """Produces every robot's command from its local information (a batch of episodes).

    Attributes:
        zeta: (B, N, 2) the broadcast avoidance state ζ (logged; zeros if the law has none).
        ref_s: (B, N) each robot's progress along the centroid reference (arc length, m); the
            scorer counts a path as done when every robot's reference has reached its end.
        abort: (B,) int, an outcome code (``core.types.ST_*``, e.g. ``ST_UNREACHABLE``) to end an
            episode with, 0 to go on.
    """

    zeta: np.ndarray
    ref_s: np.ndarray
    abort: np.ndarray

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u (B, N, 2) velocity commands in m/s, ω (B, N) yaw-rate commands in rad/s).

        ``centroid`` (B, 2) is the true centroid, which only the thesis' central-coordinator option
        may read; ``active`` (B,) marks the episodes still running.
        """
        ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


class Plant(Protocol):
    """Applies commands. ``position``/``velocity`` (B, N, 2), ``yaw`` (B, N) after each step;
    ``contact`` (B,) bool marks a physical collision the plant detected itself (or is None).
    A plant with its own dead reckoning also has ``odometry() -> Odometry``."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    contact: np.ndarray | None

    def step(self, step: int, u: np.ndarray, omega: np.ndarray, active: np.ndarray) -> None: ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


class RobotLaw(Protocol):
    """One robot's controller, for a backend that runs robot by robot (the ROS 2 agent).

    Built by the registry (``make_robot_law(scenario, robot)``) from the same compiled law as the
    batch controller, so a robot behaves alike in every backend.

    Attributes:
        robot: the robot's index i; neighbours: graph neighbours j, the row order of every
            per-neighbour array of a :class:`RobotObservation`.
        c_f: the formation gain this robot uses (1/s).
        zeta: (2,) ζ_i to broadcast (zeros for a law without diffusion).
        estimate: (2,) the robot's centroid estimate (broadcast in ``consensus`` mode).
        v_dwa: (2,) the DWA velocity to broadcast, None for a law that has none.
        reference: (2,) the point of the centroid reference it steers to; ref_s: its progress (m).
        goal_reached_reference: True once the reference reached the end of the goal path.
        unreachable: True once the law knows it cannot reach the goal (the robot should stop).
    """

    robot: int
    neighbours: tuple[int, ...]
    c_f: float
    zeta: np.ndarray
    estimate: np.ndarray
    v_dwa: np.ndarray | None
    ref_s: float
    unreachable: bool

    @property
    def reference(self) -> np.ndarray: ...

    @property
    def goal_reached_reference(self) -> bool: ...

    def reset(self) -> None: ...

    def step(self, obs: RobotObservation, dt: float | None = None) -> np.ndarray:
        """The world-frame command u_i (2,) in m/s for this observation; the state advances by dt."""
        ...
