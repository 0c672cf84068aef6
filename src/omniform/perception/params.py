"""Perception parameters, the neighbour track states, and the flat vectors the compiled code reads.

The dataclasses are what a user sets (a scenario's ``sensing.perception`` section, the ROS 2 agent);
the compiled kernels take each as a float64 vector (``*_param_vector``), indexed by the ``CP_*``,
``TP_*`` and ``OP_*`` positions below, because numba cannot take a dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from omniform.perception.lidar import LidarConfig

__all__ = [
    "ClusterParams",
    "NeighbourState",
    "ObstacleParams",
    "TrackerParams",
    "cluster_param_vector",
    "obstacle_param_vector",
    "tracker_param_vector",
]


class NeighbourState(IntEnum):
    """Per-neighbour track state."""

    TRACKED = 0  # matched this scan
    COASTING = 1  # unmatched for < lost_after scans: the prediction is reported (valid)
    LOST = 2  # unmatched for >= lost_after scans (or never seen): stale estimate, not valid
    RECOVERED = 3  # matched this scan after having been LOST


@dataclass(frozen=True)
class ClusterParams:
    """Clustering parameters.

    Attributes:
        jump_min: smallest distance threshold between consecutive points of one cluster in m.
        jump_factor: the threshold grows as ``jump_factor · Δθ · range`` (Δθ the angle between the
            two beams), so distant objects whose returns are farther apart stay whole.
        noise_rel: range noise allowance added to the threshold, as a share of the range
            (3 × the default 1 % noise).
        max_gap: number of missing (inf) beams bridged inside a cluster (dropouts).
        min_points: clusters with fewer points are dropped (isolated noise).
    """

    jump_min: float = 0.1
    jump_factor: float = 3.0
    noise_rel: float = 0.03
    max_gap: int = 2
    min_points: int = 1


@dataclass(frozen=True)
class TrackerParams:
    """Neighbour tracking parameters (lengths in m).

    Attributes:
        shroud_radius: radius of the other robots' lidar shrouds.
        margin: a robot candidate's extent may exceed the shroud diameter by this much (noise).
        gate: largest distance between a prediction and a matched centre.
        recover_gate: the same for re-acquiring a LOST neighbour.
        acquire_gate: the same for a neighbour never seen yet (its start prediction may be off by
            the placement error); ``None`` = ``recover_gate``.
        lost_after: consecutive unmatched scans before a neighbour is LOST.
        velocity_gain: smoothing of the per-scan displacement estimate (0 = constant position).
        max_step: cap on the predicted displacement per scan.
        odometry_gain: with the neighbours' broadcast odometry (``neighbour_motion``), a track
            matched again on consecutive scans is estimated as its dead-reckoned position moved
            toward the new measurement by this share (a constant-gain filter; 1 = the raw
            measurement). The dead-reckoned position is as good as the last estimate, so this
            averages the range noise of several scans: the error variance becomes g/(2−g) of one
            scan's (1/3 at 0.5). Without the odometry the raw measurement is taken.
        identify_gate: identification by motion (:mod:`omniform.perception.identify`): largest
            distance of a hypothesis' dead-reckoned point to its cluster; 0 = off (only the start
            prediction and the formation prior acquire a neighbour never seen).
        identify_distance: a teammate is identified with a cluster once that cluster has moved
            with the teammate's broadcast odometry for this distance (m) more than any other.
    """

    shroud_radius: float = 0.1
    margin: float = 0.08
    gate: float = 0.5
    recover_gate: float = 0.8
    acquire_gate: float | None = None
    lost_after: int = 3
    velocity_gain: float = 0.5
    max_step: float = 0.3
    odometry_gain: float = 0.5
    identify_gate: float = 0.2
    identify_distance: float = 0.5


@dataclass(frozen=True)
class ObstacleParams:
    """Obstacle outline fitting parameters.

    Attributes:
        circle_ratio: a circle is chosen only if its RMS residual is below this share of the
            straight line's and not above ``1.5 ×`` the polyline's.
        max_circle_radius: larger fitted circles are treated as polylines (m).
        split_tol_min: smallest split tolerance of the polyline fit (m).
        split_tol_rel: the split tolerance grows with the range by this factor (3 × the default
            1 % range noise).
        min_circle_points: fewer returns are never fitted with a circle.
        fit_range: clusters whose closest return is farther than this (m) are not fitted: their
            closest return is their closest point (saves time where the controllers do not act;
            default inf = fit every cluster).
    """

    circle_ratio: float = 0.5
    max_circle_radius: float = 3.0
    split_tol_min: float = 0.03
    split_tol_rel: float = 0.03
    min_circle_points: int = 5
    fit_range: float = float("inf")


# positions in the parameter vectors
(CP_JUMP_MIN, CP_JUMP_FACTOR, CP_NOISE_REL, CP_MAX_GAP, CP_MIN_POINTS, CP_FULL, CP_INC, CP_MIN_R, CP_MAX_R,
 N_CP) = range(10)
(TP_SHROUD, TP_MARGIN, TP_GATE, TP_RECOVER, TP_ACQUIRE, TP_LOST_AFTER, TP_VGAIN, TP_MAX_STEP, TP_ODO_GAIN,
 TP_ID_GATE, TP_ID_DIST, N_TP) = range(12)
OP_CIRCLE_RATIO, OP_MAX_R, OP_TOL_MIN, OP_TOL_REL, OP_MIN_CIRCLE_POINTS, OP_FIT_RANGE, N_OP = range(7)


def cluster_param_vector(cfg: LidarConfig, p: ClusterParams) -> np.ndarray:
    """(N_CP,) the clustering parameters and the lidar geometry clustering needs (``CP_*``)."""
    v = np.zeros(N_CP)
    v[CP_JUMP_MIN], v[CP_JUMP_FACTOR], v[CP_NOISE_REL] = p.jump_min, p.jump_factor, p.noise_rel
    v[CP_MAX_GAP], v[CP_MIN_POINTS] = p.max_gap, p.min_points
    v[CP_FULL], v[CP_INC] = float(cfg.full_circle), cfg.angle_increment
    v[CP_MIN_R], v[CP_MAX_R] = cfg.min_range, cfg.max_range
    return v


def tracker_param_vector(p: TrackerParams) -> np.ndarray:
    """(N_TP,) the tracking parameters (``TP_*``), ``acquire_gate`` resolved."""
    v = np.zeros(N_TP)
    v[TP_SHROUD], v[TP_MARGIN], v[TP_GATE], v[TP_RECOVER] = p.shroud_radius, p.margin, p.gate, p.recover_gate
    v[TP_ACQUIRE] = p.recover_gate if p.acquire_gate is None else p.acquire_gate
    v[TP_LOST_AFTER], v[TP_VGAIN], v[TP_MAX_STEP] = p.lost_after, p.velocity_gain, p.max_step
    v[TP_ODO_GAIN] = p.odometry_gain
    v[TP_ID_GATE], v[TP_ID_DIST] = p.identify_gate, p.identify_distance
    return v


def obstacle_param_vector(p: ObstacleParams) -> np.ndarray:
    """(N_OP,) the outline fitting parameters (``OP_*``)."""
    return np.array([p.circle_ratio, p.max_circle_radius, p.split_tol_min, p.split_tol_rel,
                     p.min_circle_points, p.fit_range], dtype=np.float64)
