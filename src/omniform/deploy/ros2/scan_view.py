"""The agent's last lidar scan: perceived, world-aligned, and moved by odometry until the next one.

Each scan goes through the simulators' compiled perception (:class:`omniform.perception.ScanPerception`,
the single-scan entry of the batched kernel), tracking every other robot's identity; the result is
kept in world-aligned axes with where the robot (and, by their broadcast, the others) were at the
scan, so that between scans the observation is the scan moved by the odometry since it — the
:func:`omniform.simulation.sensors.between_scans.observe_between_scans` rules of ``sensing.mode:
lidar``.
"""

from __future__ import annotations

import math

import numpy as np

from omniform.perception import LidarConfig, NeighbourState, ScanPerception, TrackerParams
from omniform.perception.obstacles import moved_away_rows

__all__ = ["ScanView", "rot"]

#: scans in a row on which the robot's goal slot must be blocked before it counts as unreachable
BLOCKED_SCANS = 3


def rot(yaw: float) -> np.ndarray:
    """(2, 2) rotation by ``yaw`` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


class ScanView:
    """One robot's perception of its scans (T = every other robot's track).

    Args:
        others: the other robots' indices, the track order.
        prior_world: (T, 2) where the tracker first expects them, p_j − p_i in world axes.
        lidar: the lidar geometry.
        broadcast: the teammates' relayed displacements move their tracks (``broadcast_motion``).
        compensate: between scans, move the scan by the odometry (``perception.compensate_motion``).

    Attributes:
        rel: (T, 2) p_j − p_i of the last scan, world axes; valid: (T,) not LOST.
        away: (M, 2) p_i − q of the obstacles' closest points, world axes.
        xy: (2,) where the robot was at the scan; others_xy: (T, 2) the others by their broadcast
            (NaN: not heard).
        states: (T,) :class:`~omniform.perception.NeighbourState` of every track.
        unreachable: the robot's goal slot lay inside a seen obstacle on ``BLOCKED_SCANS`` scans in a row.
    """

    def __init__(
        self,
        others: list[int],
        prior_world: np.ndarray,
        lidar: LidarConfig,
        broadcast: bool,
        compensate: bool,
    ):
        t = len(others)
        self.others = others
        self.prior_world = prior_world
        self.broadcast = broadcast
        self.compensate = compensate
        #: look for a teammate never seen yet near the prior (off while the formation squeezes:
        #: the prior is the designed shape, as in the simulators' lidar sensing)
        self.acquire = True
        self.set_lidar(lidar)
        self.last_pose: tuple[float, float, float] | None = None
        self.rel = np.zeros((t, 2))
        self.valid = np.zeros(t, dtype=bool)
        self.away = np.zeros((0, 2))
        self.away_static = np.zeros(0, dtype=bool)  # the scan's cluster-edge rows of away
        self.xy = np.zeros(2)
        self.others_xy = np.full((t, 2), np.nan)
        self.states = np.full(t, int(NeighbourState.LOST))
        self.blocked_scans = 0
        self.unreachable = False

    def set_lidar(self, cfg: LidarConfig) -> None:
        """A new lidar geometry: the compiled tracker holds the beam geometry, so it is rebuilt at
        the next scan."""
        self.lidar = cfg
        self.tracker: ScanPerception | None = None

    def take(
        self,
        ranges: np.ndarray,
        pose: tuple[float, float, float],
        others_xy: np.ndarray,
        slot: np.ndarray,
        margin: float,
    ) -> None:
        """Perceive one scan taken at the world pose (x, y, yaw).

        Args:
            ranges: (beams,) ranges in m.
            others_xy: (T, 2) the others' world positions now by their broadcast (NaN: not heard).
            slot: (2,) the robot's goal slot in the world frame, tested against the seen obstacles
                when it is within 90 % of the lidar's range.
            margin: how near (m) the returns of an obstacle that is no circle may come to the slot.
        """
        x, y, yaw = pose
        motion = None
        nbr_motion = None
        if self.last_pose is not None:
            px, py, pyaw = self.last_pose
            d = rot(-pyaw) @ np.array([x - px, y - py])
            motion = (float(d[0]), float(d[1]), float(yaw - pyaw))
            if self.broadcast:
                # the teammates' displacements since the previous scan, in its robot frame (a NaN
                # row: not heard at one of the two scans); rows @ R(pyaw) = R(−pyaw) · each row
                nbr_motion = (others_xy - self.others_xy) @ rot(pyaw)
        self.last_pose = (x, y, yaw)
        # the goal slot in the robot frame, if in lidar range
        local = rot(-yaw) @ (np.asarray(slot, dtype=np.float64) - np.array([x, y]))
        in_range = math.hypot(*local) <= 0.9 * self.lidar.max_range
        if self.tracker is None:
            prior = self.prior_world @ rot(yaw)  # row form of R(−yaw)·v: world → robot frame
            off = TrackerParams(shroud_radius=self.lidar.shroud_radius, acquire_gate=0.0)
            params = None if self.acquire else off
            self.tracker = ScanPerception(self.others, prior, self.lidar, params=params)
        f = self.tracker.update(ranges, motion, local if in_range else None, margin, nbr_motion)
        self.states = f.states
        r = rot(yaw)
        self.rel = f.rel @ r.T  # robot frame → world axes
        self.valid = np.asarray(f.valid, dtype=bool)
        self.away = f.away @ r.T
        self.away_static = np.zeros(len(self.away), dtype=bool) if f.edge is None else f.edge.copy()
        self.xy = np.array([x, y])
        self.others_xy = others_xy
        self.blocked_scans = self.blocked_scans + 1 if f.blocked else 0
        # a single scan can mistake a shroud for an obstacle; a slot blocked on 3 scans in a row is not
        self.unreachable = self.blocked_scans >= BLOCKED_SCANS

    def moved(self, x: float, y: float, others_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rel (T, 2), away (M, 2)) of the last scan moved to the robot's position (x, y) now and
        the others' broadcast positions ``others_xy`` (T, 2) now (with ``compensate``)."""
        rel = self.rel
        away = self.away
        if self.compensate:
            m = np.array([x, y]) - self.xy
            rel = rel - m
            # every closest point as its obstacle's supporting half-plane, an edge as a point
            away = moved_away_rows(np.ascontiguousarray(away, dtype=np.float64), self.away_static, m[0], m[1])
            if self.broadcast:
                d = others_xy - self.others_xy
                rel = rel + np.where(np.isnan(d), 0.0, d)
        return rel, away
