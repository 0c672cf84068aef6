"""Reference perception (numpy): one scan → neighbours and obstacles (:func:`perceive`), a batched
helper with the outputs of :class:`omniform.perception.batch.FastPerception`, and the goal-slot test
of :class:`omniform.perception.single_scan.ScanPerception` on the fitted shapes (:func:`slot_in_shapes`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tests.perception.reference.clustering import Cluster, ScanStats, cluster_scan, validate_scan_stats
from tests.perception.reference.neighbours import NeighbourEstimate, NeighbourTracker
from tests.perception.reference.obstacles import ObstacleSet, detect_obstacles

from omniform.perception.lidar import LidarConfig
from omniform.perception.params import ClusterParams, ObstacleParams, TrackerParams

__all__ = ["BatchPerception", "Perception", "perceive", "slot_in_shapes"]


@dataclass(frozen=True)
class Perception:
    """Everything one robot perceives from one scan (robot frame).

    Attributes:
        ranges: the validated scan (no return = inf).
        stats: what validation replaced.
        clusters: the scan's clusters.
        neighbours: tracked neighbours (``None`` without a tracker).
        obstacles: every non-robot cluster as an obstacle, nearest first.
    """

    ranges: np.ndarray
    stats: ScanStats
    clusters: tuple[Cluster, ...]
    neighbours: NeighbourEstimate | None
    obstacles: ObstacleSet


def perceive(
    ranges: object,
    cfg: LidarConfig,
    tracker: NeighbourTracker | None = None,
    own_motion: Sequence[float] | np.ndarray | None = None,
    cluster_params: ClusterParams | None = None,
    obstacle_params: ObstacleParams | None = None,
    neighbour_motion: np.ndarray | None = None,
) -> Perception:
    """Validate, cluster, track neighbours (if a tracker is given) and detect obstacles.

    Args:
        ranges: (cfg.beams,) ranges (simulated or a ROS ``LaserScan.ranges``).
        cfg: the lidar geometry (beam angles, mount, range limits).
        tracker: the robot's :class:`NeighbourTracker` (updated in place).
        own_motion: (dx, dy, dyaw) since the previous scan in the previous robot frame, if known.
        neighbour_motion: (K, 2) the tracked neighbours' own displacements since the previous scan
            (their broadcast odometry) in the previous robot frame, if known
            (:meth:`NeighbourTracker.update`).

    Raises:
        ScanError: the scan has the wrong length or shape.
    """
    r, stats = validate_scan_stats(ranges, cfg.beams, cfg.min_range, cfg.max_range)
    clusters = cluster_scan(r, cfg, cluster_params)
    nb = None
    robot_clusters: Sequence[int] = ()
    if tracker is not None:
        nb = tracker.update(clusters, own_motion, neighbour_motion=neighbour_motion)
        robot_clusters = [int(c) for c in nb.cluster if c >= 0]
    obstacles = detect_obstacles(clusters, robot_clusters, obstacle_params)
    return Perception(ranges=r, stats=stats, clusters=tuple(clusters), neighbours=nb, obstacles=obstacles)


class BatchPerception:
    """A tracker per (episode, robot) and fixed-size outputs for the batch simulator.

    Args:
        episodes: B.
        neighbours: per robot the list of robot indices it tracks (e.g. every other robot, or the
            graph neighbours); row k of the outputs is the k-th entry.
        desired: (N, 2) desired formation positions (world frame), the initial predictions.
        cfg: the lidar.
        headings: (B, N) initial yaw (rad); zero when omitted.
        max_obstacles: M, obstacle rows kept per robot (nearest first).
        tracker_params, cluster_params, obstacle_params: see the respective modules.
        start: (N, 2) or (B, N, 2) expected start positions (world frame), the trackers' start
            prediction; default ``desired``.

    :meth:`update` returns arrays in each robot's own frame; rotate by its heading to use them in
    the world frame.
    """

    def __init__(
        self,
        episodes: int,
        neighbours: Sequence[Sequence[int]],
        desired: np.ndarray,
        cfg: LidarConfig,
        headings: np.ndarray | None = None,
        max_obstacles: int = 16,
        tracker_params: TrackerParams | None = None,
        cluster_params: ClusterParams | None = None,
        obstacle_params: ObstacleParams | None = None,
        start: np.ndarray | None = None,
    ):
        self.cfg = cfg
        self.episodes = episodes
        self.n_robots = len(neighbours)
        self.max_neighbours = max((len(n) for n in neighbours), default=0)
        self.max_obstacles = max_obstacles
        self.cluster_params = cluster_params
        self.obstacle_params = obstacle_params
        tp = TrackerParams(shroud_radius=cfg.shroud_radius) if tracker_params is None else tracker_params
        hd = np.zeros((episodes, self.n_robots)) if headings is None else np.asarray(headings, dtype=float)
        s0 = None if start is None else np.broadcast_to(np.asarray(start, dtype=float),
                                                         (episodes, self.n_robots, 2))
        self.trackers = [
            [NeighbourTracker.from_formation(i, neighbours[i], desired, float(hd[b, i]), tp,
                                             None if s0 is None else s0[b])
             for i in range(self.n_robots)]
            for b in range(episodes)
        ]

    def update(
        self, ranges: np.ndarray, own_motion: np.ndarray | None = None,
        neighbour_motion: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Perceive every robot's scan.

        Args:
            ranges: (B, N, beams) scans.
            own_motion: optional (B, N, 3) dx, dy, dyaw since the previous scan (previous robot frame).
            neighbour_motion: optional (B, N, K, 2) the tracked robots' own displacements since the
                previous scan (broadcast odometry), in each robot's previous frame.

        Returns:
            ``rel`` (B, N, K, 2), ``valid`` (B, N, K) bool, ``away`` (B, N, M, 2) and
            ``count`` (B, N) int (valid obstacle rows, nearest first). Rows beyond a robot's
            neighbour count are zero and invalid.
        """
        B, N, K, M = self.episodes, self.n_robots, self.max_neighbours, self.max_obstacles
        r = np.asarray(ranges)
        if r.shape[:2] != (B, N):
            raise ValueError(f"ranges must be ({B}, {N}, beams), got {r.shape}")
        rel = np.zeros((B, N, K, 2))
        valid = np.zeros((B, N, K), dtype=bool)
        away = np.zeros((B, N, M, 2))
        count = np.zeros((B, N), dtype=np.int64)
        for b in range(B):
            for i in range(N):
                motion = None if own_motion is None else own_motion[b, i]
                tr = self.trackers[b][i]
                nm = None if neighbour_motion is None else np.asarray(neighbour_motion)[b, i, : tr.size]
                res = perceive(r[b, i], self.cfg, tr, motion, self.cluster_params,
                               self.obstacle_params, nm)
                nb = res.neighbours
                if nb is not None and nb.ids.size:
                    rel[b, i, : nb.ids.size] = nb.rel
                    valid[b, i, : nb.ids.size] = nb.valid
                m = min(M, res.obstacles.count)
                away[b, i, :m] = res.obstacles.away[:m]
                count[b, i] = m
        return rel, valid, away, count


def slot_in_shapes(res: Perception, slot: np.ndarray, margin: float) -> bool:
    """Whether ``slot`` (robot frame, m) is inside a seen obstacle: inside a fitted circle + margin,
    or within ``margin`` of the returns of any other outline."""
    for shape, c_idx in zip(res.obstacles.shapes, res.obstacles.cluster, strict=True):
        if shape.kind == "circle":
            if math.hypot(*(slot - shape.center)) < shape.radius + margin:
                return True
            continue
        pts = np.asarray(res.clusters[int(c_idx)].points).reshape(-1, 2)
        if pts.size and float(np.min(np.hypot(*(pts - slot).T))) < margin:
            return True
    return False
