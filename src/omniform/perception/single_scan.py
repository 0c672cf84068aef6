"""One robot, one scan at a time: the perception a robot's own process runs (the ROS 2 agent node).

:class:`ScanPerception` keeps one robot's neighbour tracks between scans and perceives each scan with
the same compiled pipeline the simulators run per episode and robot
(:func:`omniform.perception.pipeline.perceive_one`: validation, clustering, neighbour tracking,
closest point of every obstacle outline), so a robot behind ROS 2 sees what it would see in the
batch simulator.

Besides the controller's inputs it answers the one question the agent asks about the fitted
shapes: whether a point (the robot's own goal slot) lies inside an obstacle it sees — inside a
fitted circle, or within a margin of the returns of any other outline
(:func:`omniform.perception.slots.slot_blocked`).

Everything is compiled with ``cache=True``; :func:`compile_scan_perception` builds (or loads) it
once, so a node can do that before it takes its first scan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from omniform.perception.clustering import read_scan
from omniform.perception.identify import HYP_SLOTS, clear_hypotheses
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
from omniform.perception.pipeline import perceive_one
from omniform.perception.slots import slot_blocked

__all__ = ["ScanPerception", "ScanResult", "compile_scan_perception"]

LOST = int(NeighbourState.LOST)


@dataclass(frozen=True)
class ScanResult:
    """What one scan gave (robot frame, m): the tracked neighbours and the obstacles.

    Attributes:
        rel: (K, 2) estimated p_j − p_i per tracked neighbour (stale for LOST rows).
        valid: (K,) bool, whether ``rel`` is current (not LOST).
        states: (K,) :class:`~omniform.perception.params.NeighbourState` values.
        cluster: (K,) matched cluster index in this scan, −1 if none.
        closest: (M, 2) closest point of every obstacle outline, nearest first.
        edge: (M,) bool, the closest points that are the edge of what the scan shows (their motion
            is no measure of the obstacle's; ``perception.obstacles.closest_obstacles``); None: none.
        blocked: whether the ``slot`` given to :meth:`ScanPerception.update` is inside an obstacle
            (None when no slot was given).
    """

    rel: np.ndarray
    valid: np.ndarray
    states: np.ndarray
    cluster: np.ndarray
    closest: np.ndarray
    blocked: bool | None = None
    edge: np.ndarray | None = None

    @property
    def away(self) -> np.ndarray:
        """(M, 2) robot − closest point: the input of
        :func:`omniform.control.reactive.terms.avoidance_input`."""
        return -self.closest


class ScanPerception:
    """One robot's perception and neighbour tracks, one scan at a time.

    Args:
        ids: robot indices of the neighbours to track. Track every other robot of the formation,
            not only graph neighbours, so teammates are never taken for obstacles; use the graph
            neighbours' rows in the controller.
        predicted_rel: (K, 2) their expected p_j − p_i in the robot frame (the desired formation
            p*_j − p*_i rotated into the robot frame): the reference for re-acquiring a LOST
            neighbour, and the start prediction unless ``start_rel`` is given.
        cfg: the lidar geometry.
        params: tracking parameters; default ``TrackerParams(shroud_radius=cfg.shroud_radius)``.
        start_rel: (K, 2) expected p_j − p_i at the start, when the robots are placed somewhere
            else than in formation; default ``predicted_rel``.
        cluster_params, obstacle_params: defaults ``ClusterParams()``, ``ObstacleParams()``.
    """

    def __init__(
        self,
        ids: Sequence[int],
        predicted_rel: np.ndarray,
        cfg: LidarConfig,
        params: TrackerParams | None = None,
        start_rel: np.ndarray | None = None,
        cluster_params: ClusterParams | None = None,
        obstacle_params: ObstacleParams | None = None,
    ):
        self.ids = np.asarray(list(ids), dtype=np.int64)
        k = self.ids.shape[0]
        prior = np.ascontiguousarray(predicted_rel, dtype=np.float64).reshape(-1, 2)
        if prior.shape[0] != k:
            raise ValueError(f"{k} neighbour ids but {prior.shape[0]} predicted positions")
        start = prior if start_rel is None else np.asarray(start_rel, dtype=np.float64).reshape(-1, 2)
        if start.shape != prior.shape:
            raise ValueError(f"start_rel must be {prior.shape}, got {start.shape}")
        self.cfg = cfg
        self.params = TrackerParams(shroud_radius=cfg.shroud_radius) if params is None else params
        self.prior = prior.copy()
        self.start = np.ascontiguousarray(start, dtype=np.float64).copy()
        self._cp = cluster_param_vector(cfg, ClusterParams() if cluster_params is None else cluster_params)
        self._tp = tracker_param_vector(self.params)
        self._op = obstacle_param_vector(ObstacleParams() if obstacle_params is None else obstacle_params)
        ang = beam_angles(cfg, body_frame=True)
        self._cos = np.ascontiguousarray(np.cos(ang))
        self._sin = np.ascontiguousarray(np.sin(ang))
        self._mount = (float(cfg.mount_offset[0]), float(cfg.mount_offset[1]))
        # a scan has at most one cluster per beam: room for every obstacle it sees
        self._closest = np.zeros((cfg.beams, 3))  # x, y and the edge flag
        self._motion = np.zeros(3)
        self._nbr_motion = np.zeros((k, 2))
        self.reset()

    @property
    def size(self) -> int:
        return int(self.ids.shape[0])

    def reset(self) -> None:
        """Back to the start: every neighbour LOST (not yet seen) at its start prediction."""
        k = self.size
        self.est = self.start.copy()
        self.vel = np.zeros((k, 2))
        self.states = np.full(k, LOST, dtype=np.int64)
        self.misses = np.full(k, int(self.params.lost_after), dtype=np.int64)
        self.seen = np.zeros(k, dtype=np.bool_)
        self.yaw = np.zeros(1)  # accumulated own rotation since the start (rotates the prior)
        self.cluster = -np.ones(k, dtype=np.int64)
        self.hyp = np.zeros((k, HYP_SLOTS, 4))
        clear_hypotheses(self.hyp)

    def update(
        self,
        ranges: object,
        own_motion: Sequence[float] | np.ndarray | None = None,
        slot: Sequence[float] | np.ndarray | None = None,
        margin: float = 0.0,
        neighbour_motion: np.ndarray | None = None,
    ) -> ScanResult:
        """Perceive one scan.

        Args:
            ranges: (cfg.beams,) ranges (an empty scan is "no data": every beam no return).
            own_motion: (dx, dy, dyaw) since the previous scan in the previous robot frame, if known.
            neighbour_motion: (K, 2) the tracked robots' own displacements since the previous scan
                (their broadcast odometry) in the previous robot frame, if known; a NaN row: that
                robot told nothing (it is no graph neighbour, or its broadcast is missing).
            slot: an (x, y) point in the robot frame to test against the fitted obstacles.
            margin: how near (m) the returns of a non-circle outline may come to ``slot``.

        Raises:
            ScanError: the scan is not numbers, not one-dimensional or has the wrong number of
                beams (:func:`~omniform.perception.clustering.read_scan`).
        """
        r = read_scan(ranges, self.cfg.beams)
        has_motion = own_motion is not None
        if has_motion:
            self._motion[:] = np.asarray(own_motion, dtype=np.float64).reshape(3)
        has_nm = neighbour_motion is not None
        if neighbour_motion is not None:
            nm = np.asarray(neighbour_motion, dtype=np.float64).reshape(-1, 2)
            if nm.shape[0] != self.size:
                raise ValueError(f"neighbour_motion must be ({self.size}, 2), got {nm.shape}")
            self._nbr_motion[:] = nm
        mx, my = self._mount
        n = perceive_one(
            r, self._cos, self._sin, mx, my, self._cp, self._tp, self._op, self.size,
            self.prior, self.est, self.vel, self.states, self.misses, self.seen, self.yaw,
            self._motion, has_motion, self._nbr_motion, has_nm, self.cluster, self._closest, self.hyp,
        )
        blocked = None
        if slot is not None:
            gx, gy = (float(v) for v in np.asarray(slot, dtype=np.float64).reshape(2))
            blocked = bool(
                slot_blocked(
                    r, self._cos, self._sin, mx, my, self._cp, self._op, self.cluster, gx, gy, float(margin)
                )
            )
        return ScanResult(
            rel=self.est.copy(),
            valid=self.states != LOST,
            states=self.states.copy(),
            cluster=self.cluster.copy(),
            closest=self._closest[:n, :2].copy(),
            blocked=blocked,
            edge=self._closest[:n, 2] > 0.5,
        )


def compile_scan_perception(cfg: LidarConfig | None = None) -> None:
    """Compile (or load from numba's on-disk cache) everything :meth:`ScanPerception.update` runs,
    on a throw-away tracker, so the first real scan does not pay for it."""
    c = LidarConfig() if cfg is None else cfg
    sp = ScanPerception([1], np.array([[0.8, 0.0]]), c)
    ranges = np.full(c.beams, np.inf)
    ranges[: max(c.beams // 8, 1)] = 2.0
    sp.update(ranges, None, (2.0, 0.5), 0.25)
    sp.update(ranges, (0.01, 0.0, 0.01), (2.0, 0.5), 0.25)
