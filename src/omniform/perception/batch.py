"""Batched perception for the simulators: every robot's scan of every episode in one compiled call.

:class:`FastPerception` keeps a set of neighbour tracks per (episode, robot) and runs
:func:`omniform.perception.pipeline.perceive_batch` (parallel over episodes × robots) on each batch
of scans; its outputs are fixed-size arrays in each robot's own frame (rotate them by the robot's
heading for world-frame control laws).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from omniform.perception.identify import HYP_SLOTS, ambiguous, clear_hypotheses
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.params import (
    ClusterParams,
    NeighbourState,
    ObstacleParams,
    TrackerParams,
    cluster_param_vector,
    obstacle_param_vector,
    tracker_param_vector,
)
from omniform.perception.pipeline import perceive_batch, scan_outputs

__all__ = ["FastPerception"]

LOST = int(NeighbourState.LOST)


class FastPerception:
    """Neighbour tracks per (episode, robot) and the batched perception of their scans.

    Args:
        episodes: B.
        neighbours: per robot the robot indices it tracks (row k of the outputs = k-th entry).
            Track every other robot of the formation, not only graph neighbours, so teammates are
            never taken for obstacles.
        desired: (N, 2) desired formation positions (world frame): the re-acquisition reference
            (rotated into each robot's frame by its initial heading).
        cfg: the lidar.
        headings: (B, N) initial yaw in rad; zero when omitted.
        max_obstacles: M, obstacle rows kept per robot (nearest first).
        tracker_params: default ``TrackerParams(shroud_radius=cfg.shroud_radius)``.
        cluster_params, obstacle_params: defaults ``ClusterParams()``, ``ObstacleParams()``.
        start: (N, 2) or (B, N, 2) expected start positions (world frame), the start prediction;
            default ``desired``.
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
        B = int(episodes)
        N = len(neighbours)
        self.cfg = cfg
        self.episodes = B
        self.n_robots = N
        self.max_neighbours = max((len(n) for n in neighbours), default=0)
        self.max_obstacles = int(max_obstacles)
        T = max(self.max_neighbours, 1)
        tpar = TrackerParams(shroud_radius=cfg.shroud_radius) if tracker_params is None else tracker_params
        self.tracker_params = tpar
        self._cp = cluster_param_vector(cfg, ClusterParams() if cluster_params is None else cluster_params)
        self._tp = tracker_param_vector(tpar)
        self._op = obstacle_param_vector(ObstacleParams() if obstacle_params is None else obstacle_params)
        ang = beam_angles(cfg, body_frame=True)
        self._cos = np.cos(ang)
        self._sin = np.sin(ang)
        self.ids = -np.ones((N, T), dtype=np.int64)
        self.n_tracks = np.zeros(N, dtype=np.int64)
        for i, nb in enumerate(neighbours):
            self.ids[i, : len(nb)] = list(nb)
            self.n_tracks[i] = len(nb)
        hd = np.zeros((B, N)) if headings is None else np.broadcast_to(np.asarray(headings, float), (B, N))
        d = np.asarray(desired, dtype=np.float64)
        s0 = d if start is None else np.asarray(start, dtype=np.float64)
        s0 = np.broadcast_to(s0, (B, N, 2))
        self.prior = np.zeros((B, N, T, 2))
        self.start_rel = np.zeros((B, N, T, 2))
        c, s = np.cos(hd), np.sin(hd)
        for i, nb in enumerate(neighbours):
            k = len(nb)
            if k == 0:
                continue
            w = d[list(nb)] - d[i]  # (k, 2) world frame → robot frame: R(−heading)
            self.prior[:, i, :k, 0] = w[None, :, 0] * c[:, i, None] + w[None, :, 1] * s[:, i, None]
            self.prior[:, i, :k, 1] = -w[None, :, 0] * s[:, i, None] + w[None, :, 1] * c[:, i, None]
            ws = s0[:, list(nb)] - s0[:, i : i + 1]  # (B, k, 2)
            self.start_rel[:, i, :k, 0] = ws[..., 0] * c[:, i, None] + ws[..., 1] * s[:, i, None]
            self.start_rel[:, i, :k, 1] = -ws[..., 0] * s[:, i, None] + ws[..., 1] * c[:, i, None]
        self.reset()

    def reset(self) -> None:
        """Every track back to the start: LOST (not yet seen) at its start prediction."""
        B, N, T = self.prior.shape[:3]
        self.est = self.start_rel.copy()
        self.vel = np.zeros((B, N, T, 2))
        self.states = np.full((B, N, T), LOST, dtype=np.int64)
        self.misses = np.full((B, N, T), int(self.tracker_params.lost_after), dtype=np.int64)
        self.seen = np.zeros((B, N, T), dtype=np.bool_)
        self.yaw = np.zeros((B, N, 1))
        self.cluster = -np.ones((B, N, T), dtype=np.int64)
        # (x, y) of each obstacle's closest point and its edge flag (perception.obstacles.closest_obstacles)
        self.closest = np.zeros((B, N, self.max_obstacles, 3))
        self.away_edge = np.zeros((B, N, self.max_obstacles), dtype=np.bool_)
        self.n_obstacles = np.zeros((B, N), dtype=np.int64)
        self.hyp = np.zeros((B, N, T, HYP_SLOTS, 4))
        clear_hypotheses(self.hyp)

    def update(
        self, ranges: np.ndarray, own_motion: np.ndarray | None = None, active: np.ndarray | None = None,
        neighbour_motion: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Perceive every robot's scan (outputs in each robot's frame).

        Args:
            ranges: (B, N, beams) scans.
            own_motion: optional (B, N, 3) dx, dy, dyaw since the previous scan (previous robot frame).
            active: optional (B,) bool; episodes marked False are left untouched (finished ones).
            neighbour_motion: optional (B, N, K, 2) the tracked robots' own displacements since the
                previous scan (their broadcast odometry), in each robot's previous frame; a NaN row
                means that robot told nothing (as if ``neighbour_motion`` were None for it).

        Returns:
            ``rel`` (B, N, K, 2), ``valid`` (B, N, K) bool, ``away`` (B, N, M, 2) = −closest point,
            ``count`` (B, N) valid obstacle rows. Track states are in ``self.states``, matched
            clusters in ``self.cluster``; ``self.away_edge`` (B, N, M) bool marks the rows of
            ``away`` that are the edge of what the scan shows (``closest_obstacles``).
        """
        B, N = self.episodes, self.n_robots
        r = np.ascontiguousarray(ranges, dtype=np.float64)
        if r.ndim != 3 or r.shape[:2] != (B, N) or r.shape[2] != self.cfg.beams:
            raise ValueError(f"ranges must be ({B}, {N}, {self.cfg.beams}), got {r.shape}")
        has_motion = own_motion is not None
        motion = (np.ascontiguousarray(own_motion, dtype=np.float64) if has_motion
                  else np.zeros((B, N, 3)))
        if motion.shape != (B, N, 3):
            raise ValueError(f"own_motion must be ({B}, {N}, 3), got {motion.shape}")
        act = np.ones(B, dtype=np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)
        T = self.prior.shape[2]
        has_nm = neighbour_motion is not None
        nm = np.zeros((B, N, T, 2))
        if neighbour_motion is not None:
            given = np.asarray(neighbour_motion, dtype=np.float64)
            K0 = self.max_neighbours
            if given.shape != (B, N, K0, 2):
                raise ValueError(f"neighbour_motion must be ({B}, {N}, {K0}, 2), got {given.shape}")
            nm[:, :, :K0] = given
        mx, my = (float(v) for v in self.cfg.mount_offset)
        perceive_batch(
            r, self._cos, self._sin, mx, my, self._cp, self._tp, self._op, self.n_tracks,
            self.prior, self.est, self.vel, self.states, self.misses, self.seen, self.yaw, motion,
            has_motion, nm, has_nm, act, self.cluster, self.closest, self.n_obstacles, self.hyp,
        )
        rel, valid, away, count, self.away_edge = scan_outputs(
            self.est, self.states, self.n_tracks, self.max_neighbours, LOST, self.closest, self.n_obstacles
        )
        return rel, valid, away, count

    def ambiguous(self) -> np.ndarray:
        """(B, N, K) bool: teammates whose identity is ambiguous (two or more clusters moved like
        them for ``identify_distance``); they are held LOST (not valid) until their motions differ
        (:mod:`omniform.perception.identify`)."""
        K = self.max_neighbours
        d = float(self.tracker_params.identify_distance)
        out = np.zeros((self.episodes, self.n_robots, K), dtype=np.bool_)
        for b, i, k in np.ndindex(out.shape):
            if k < self.n_tracks[i] and not self.seen[b, i, k]:
                out[b, i, k] = ambiguous(self.hyp[b, i, k], d)
        return out
