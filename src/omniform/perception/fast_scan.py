"""One robot, one scan at a time, in compiled code: the single-scan entry point of :mod:`.fast`.

:class:`ScanPerception` is what a robot's own process runs (the ROS 2 agent node): it keeps one
robot's neighbour tracks between scans and perceives each scan with the same compiled kernel as the
batched :class:`~omniform.perception.fast.FastPerception` (``fast._perceive_one``: validation,
clustering, neighbour tracking, closest point of every obstacle outline), so it gives the same
neighbour identities and states and the same obstacle closest points as the reference
:func:`omniform.perception.pipeline.perceive` with a
:class:`~omniform.perception.neighbours.NeighbourTracker` (to rounding; ``tests/perception/
test_fast_scan.py`` compares both on simulated scans).

Besides the controller's inputs it answers the one question the agent asks about the fitted
shapes: whether a point (the robot's own goal slot) lies inside an obstacle it sees — inside a
fitted circle, or within a margin of the returns of any other outline (:func:`slot_blocked`).

Everything is compiled with ``cache=True``; :func:`compile_scan_perception` builds (or loads) it
once, so a node can do that before it takes its first scan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from omniform.perception._cache import invalidate_stale_cache
from omniform.perception.clustering import ClusterParams, ScanError
from omniform.perception.fast import (
    _perceive_one,
    cluster_param_vector,
    obstacle_param_vector,
    scan_clusters,
    tracker_param_vector,
)
from omniform.perception.fast_fit import (
    OP_CIRCLE_RATIO,
    OP_FIT_RANGE,
    OP_MAX_R,
    OP_MIN_CIRCLE_POINTS,
    OP_TOL_MIN,
    OP_TOL_REL,
    _circle,
    _line,
    _polyline_closest,
)
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.neighbours import NeighbourState, TrackerParams
from omniform.perception.obstacles import ObstacleParams

__all__ = ["ScanPerception", "ScanResult", "compile_scan_perception", "slot_blocked"]

# fast_scan's compiled functions inline those of fast and fast_fit: a change there makes them stale
invalidate_stale_cache(("fast_scan",), ("fast.py", "fast_fit.py", "fast_scan.py"), "fast_scan")

LOST = int(NeighbourState.LOST)


@njit(cache=True, error_model="numpy")
def _outline_blocks(
    pts: np.ndarray, rr: np.ndarray, op: np.ndarray, gx: float, gy: float, margin: float
) -> bool:
    """Whether (gx, gy) is inside one obstacle cluster's fitted outline (``fit_obstacle``'s shape):
    inside its circle + margin when the fit chose a circle, else within ``margin`` of a return."""
    n = pts.shape[0]
    dn = np.inf
    near = np.inf
    for k in range(n):
        dn = min(dn, math.hypot(pts[k, 0], pts[k, 1]))
        near = min(near, math.hypot(pts[k, 0] - gx, pts[k, 1] - gy))
    by_points = near < margin
    if n < 3 or dn > op[OP_FIT_RANGE] or n < op[OP_MIN_CIRCLE_POINTS]:
        return by_points  # a point or a polyline
    cx, cy, r, c_rms = _circle(pts, 10)
    inside = math.hypot(gx - cx, gy - cy) < r + margin
    if inside == by_points:
        return inside  # the same answer whichever shape the fit chose
    # otherwise decide the shape as fit_obstacle does (the polyline fit is the expensive part)
    if not (0.0 < r <= op[OP_MAX_R] and math.hypot(cx, cy) > dn):
        return by_points
    line_rms = _line(pts, 0, n - 1)[4]
    if not c_rms < op[OP_CIRCLE_RATIO] * line_rms:
        return by_points
    tol = np.empty(n)
    for k in range(n):
        tol[k] = max(op[OP_TOL_MIN], op[OP_TOL_REL] * rr[k])
    poly_rms = _polyline_closest(pts, tol)[2]
    return inside if c_rms <= 1.5 * poly_rms + 1e-3 else by_points


@njit(cache=True, error_model="numpy")
def slot_blocked(
    raw: np.ndarray,
    cos_b: np.ndarray,
    sin_b: np.ndarray,
    mount_x: float,
    mount_y: float,
    cp: np.ndarray,
    op: np.ndarray,
    robot_clusters: np.ndarray,
    gx: float,
    gy: float,
    margin: float,
) -> bool:
    """Whether the point (gx, gy) (robot frame, m) is inside an obstacle seen in the scan ``raw``.

    The scan is validated and clustered as in ``fast._perceive_one`` (so cluster indices agree with
    its ``cluster_of``); the clusters in ``robot_clusters`` (tracked neighbours, −1 = none) are not
    obstacles.
    """
    r, px, py, order, start, nc = scan_clusters(raw, cos_b, sin_b, mount_x, mount_y, cp)
    for k in range(nc):
        robot = False
        for c in robot_clusters:
            robot = robot or c == k
        if robot:
            continue
        m = start[k + 1] - start[k]
        pts = np.empty((m, 2))
        rr = np.empty(m)
        for q in range(m):
            pts[q, 0] = px[order[start[k] + q]]
            pts[q, 1] = py[order[start[k] + q]]
            rr[q] = r[order[start[k] + q]]
        if _outline_blocks(pts, rr, op, gx, gy, margin):
            return True
    return False


@njit(cache=True, error_model="numpy")
def perceive_scan(
    raw: np.ndarray,
    cos_b: np.ndarray,
    sin_b: np.ndarray,
    mount_x: float,
    mount_y: float,
    cp: np.ndarray,
    tp: np.ndarray,
    op: np.ndarray,
    prior: np.ndarray,
    est: np.ndarray,
    vel: np.ndarray,
    states: np.ndarray,
    misses: np.ndarray,
    seen: np.ndarray,
    yaw: np.ndarray,
    motion: np.ndarray,
    has_motion: bool,
    nbr_motion: np.ndarray,
    has_nbr_motion: bool,
    cluster_of: np.ndarray,
    closest: np.ndarray,
) -> int:
    """One robot's scan (``fast._perceive_one`` with T = prior.shape[0] tracks): track arrays are
    updated in place; returns the number of obstacle clusters (their closest points, nearest first,
    in ``closest``). nbr_motion (T, 2): the tracked robots' broadcast displacements (if has_nbr_motion)."""
    return _perceive_one(
        raw,
        cos_b,
        sin_b,
        mount_x,
        mount_y,
        cp,
        tp,
        op,
        prior.shape[0],
        prior,
        est,
        vel,
        states,
        misses,
        seen,
        yaw,
        motion,
        has_motion,
        nbr_motion,
        has_nbr_motion,
        cluster_of,
        closest,
    )


@dataclass(frozen=True)
class ScanResult:
    """What one scan gave (robot frame, m), as ``perceive``'s neighbours and obstacles.

    Attributes:
        rel: (K, 2) estimated p_j − p_i per tracked neighbour (stale for LOST rows).
        valid: (K,) bool, whether ``rel`` is current (not LOST).
        states: (K,) :class:`~omniform.perception.neighbours.NeighbourState` values.
        cluster: (K,) matched cluster index in this scan, −1 if none.
        closest: (M, 2) closest point of every obstacle outline, nearest first.
        blocked: whether the ``slot`` given to :meth:`ScanPerception.update` is inside an obstacle
            (None when no slot was given).
    """

    rel: np.ndarray
    valid: np.ndarray
    states: np.ndarray
    cluster: np.ndarray
    closest: np.ndarray
    blocked: bool | None = None

    @property
    def away(self) -> np.ndarray:
        """(M, 2) robot − closest point: the input of ``avoidance_input``."""
        return -self.closest


class ScanPerception:
    """One robot's compiled perception and neighbour tracks (the arguments of ``NeighbourTracker``).

    Args:
        ids: robot indices of the neighbours to track (every other robot of the formation).
        predicted_rel: (K, 2) their expected p_j − p_i in the robot frame: the reference for
            re-acquiring a LOST neighbour, and the start prediction unless ``start_rel`` is given.
        cfg: the lidar geometry.
        params: tracking parameters (``TrackerParams()`` by default, as ``NeighbourTracker``).
        start_rel: (K, 2) expected p_j − p_i at the start; default ``predicted_rel``.
        cluster_params, obstacle_params: as for ``perceive``.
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
        self.params = TrackerParams() if params is None else params
        self.prior = prior.copy()
        self.start = np.ascontiguousarray(start, dtype=np.float64).copy()
        self._cp = cluster_param_vector(cfg, ClusterParams() if cluster_params is None else cluster_params)
        self._tp = tracker_param_vector(self.params)
        self._op = obstacle_param_vector(ObstacleParams() if obstacle_params is None else obstacle_params)
        ang = beam_angles(cfg, body_frame=True)
        self._cos = np.ascontiguousarray(np.cos(ang))
        self._sin = np.ascontiguousarray(np.sin(ang))
        self._mount = (float(cfg.mount_offset[0]), float(cfg.mount_offset[1]))
        # a scan has at most one cluster per beam: room for every obstacle, as perceive keeps them all
        self._closest = np.zeros((cfg.beams, 2))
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
                (their broadcast odometry) in the previous robot frame, if known (as ``perceive``);
                a NaN row: that robot told nothing (it is no graph neighbour, or its broadcast is
                missing).
            slot: an (x, y) point in the robot frame to test against the fitted obstacles.
            margin: how near (m) the returns of a non-circle outline may come to ``slot``.

        Raises:
            ScanError: the scan is not one-dimensional or has the wrong number of beams.
        """
        try:
            r = np.ascontiguousarray(ranges, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ScanError(f"scan ranges are not numbers: {exc}") from exc
        if r.ndim != 1:
            raise ScanError(f"a scan must be one-dimensional (beams,), got shape {r.shape}")
        if r.size == 0:
            r = np.full(self.cfg.beams, np.inf)
        if r.size != self.cfg.beams:
            raise ScanError(
                f"scan has {r.size} beams but the lidar is configured for {self.cfg.beams}; "
                "check LidarConfig.beams against the driver's angle_increment"
            )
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
        n = perceive_scan(
            r,
            self._cos,
            self._sin,
            mx,
            my,
            self._cp,
            self._tp,
            self._op,
            self.prior,
            self.est,
            self.vel,
            self.states,
            self.misses,
            self.seen,
            self.yaw,
            self._motion,
            has_motion,
            self._nbr_motion,
            has_nm,
            self.cluster,
            self._closest,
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
            closest=self._closest[:n].copy(),
            blocked=blocked,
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
