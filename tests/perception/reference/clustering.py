"""Reference scan validation and clustering of one lidar scan, in the robot's own frame (numpy).

The readable counterpart of :mod:`omniform.perception.clustering`, which the tests compare it with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omniform.perception.clustering import read_scan
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.params import ClusterParams

__all__ = [
    "Cluster",
    "ScanStats",
    "cluster_scan",
    "scan_points",
    "validate_scan",
    "validate_scan_stats",
]


@dataclass(frozen=True)
class ScanStats:
    """What :func:`validate_scan_stats` replaced by ``inf`` (no return).

    Attributes:
        beams: scan length.
        nan: NaN readings.
        negative: negative readings (including −inf).
        out_of_range: readings of 0 or outside [``min_range``, ``max_range``].
        returns: finite readings left.
    """

    beams: int
    nan: int
    negative: int
    out_of_range: int
    returns: int

    @property
    def empty(self) -> bool:
        """No return at all (an inf-only or empty scan)."""
        return self.returns == 0


def validate_scan_stats(
    ranges: object, expected_beams: int, min_range: float = 0.0, max_range: float = np.inf
) -> tuple[np.ndarray, ScanStats]:
    """Check a scan and normalize every kind of "no return" to ``inf``.

    Args:
        ranges: one scan, (beams,) numbers in m (a list or array; a ROS ``LaserScan.ranges``).
        expected_beams: the number of beams the lidar produces; an empty scan (0 beams) is accepted
            as "no data" and gives an all-``inf`` scan of this length.
        min_range, max_range: readings of 0 or outside this interval count as no return.

    Returns:
        ``(ranges, stats)``: a new float64 (expected_beams,) array with NaN, negative, zero and
        out-of-range values replaced by ``inf``, and the counts.

    Raises:
        ScanError: the scan is not one-dimensional or has a length other than ``expected_beams``.
    """
    r = read_scan(ranges, expected_beams).copy()  # the product's shape checks and messages
    nan = np.isnan(r)
    neg = r < 0.0
    r[nan | neg] = np.inf
    bad = (r == 0.0) | (r < min_range) | ((r > max_range) & np.isfinite(r))
    r[bad] = np.inf
    stats = ScanStats(
        beams=int(r.size),
        nan=int(nan.sum()),
        negative=int(neg.sum()),
        out_of_range=int(bad.sum()),
        returns=int(np.isfinite(r).sum()),
    )
    return r, stats


def validate_scan(ranges: object, expected_beams: int) -> np.ndarray:
    """:func:`validate_scan_stats` without the counts: a float64 (expected_beams,) copy, no return = inf."""
    return validate_scan_stats(ranges, expected_beams)[0]


def scan_points(ranges: np.ndarray, cfg: LidarConfig) -> np.ndarray:
    """(beams, 2) beam end points in the robot (body) frame in m; non-finite ranges give NaN rows."""
    a = beam_angles(cfg, body_frame=True)
    r = np.where(np.isfinite(ranges), ranges, np.nan)
    pts = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    return pts + np.asarray(cfg.mount_offset, dtype=np.float64)


@dataclass(frozen=True)
class Cluster:
    """Consecutive returns of one object.

    Attributes:
        indices: (n,) beam indices in scan order (a cluster across ±180° continues from the last
            beams into the first ones).
        points: (n, 2) return points in the robot frame in m.
        ranges: (n,) measured ranges in m.
    """

    indices: np.ndarray
    points: np.ndarray
    ranges: np.ndarray

    @property
    def size(self) -> int:
        return int(self.indices.shape[0])

    @property
    def centroid(self) -> np.ndarray:
        return np.asarray(self.points.mean(axis=0))

    @property
    def closest_point(self) -> np.ndarray:
        """The return point nearest to the robot's origin."""
        return np.asarray(self.points[int(np.argmin(np.hypot(self.points[:, 0], self.points[:, 1])))])

    @property
    def extent(self) -> float:
        """Largest distance between two points of the cluster in m."""
        d = self.points[:, None, :] - self.points[None, :, :]
        return float(np.sqrt((d**2).sum(axis=2)).max()) if self.size > 1 else 0.0


def cluster_scan(ranges: np.ndarray, cfg: LidarConfig, params: ClusterParams | None = None) -> list[Cluster]:
    """Split a validated scan into clusters of consecutive returns.

    Two returns ``p`` (beam a) and ``q`` (beam b > a, with at most ``max_gap`` inf beams between
    them) belong to one cluster when
    ``‖p − q‖ ≤ max(jump_min, jump_factor·(b − a)·Δθ·r) + noise_rel·r`` with ``r = max(r_a, r_b)``.
    On a full-circle lidar the first and the last cluster are merged when they meet that test
    across the ±180° seam.
    """
    p = ClusterParams() if params is None else params
    r = np.asarray(ranges, dtype=np.float64)
    pts = scan_points(r, cfg)
    finite = np.flatnonzero(np.isfinite(r))
    if finite.size == 0:
        return []
    inc = cfg.angle_increment

    def joins(a: np.ndarray, b: np.ndarray, steps: np.ndarray) -> np.ndarray:
        far = np.maximum(r[a], r[b])
        thr = np.maximum(p.jump_min, p.jump_factor * steps * inc * far) + p.noise_rel * far
        d = pts[a] - pts[b]
        return np.asarray((steps - 1 <= p.max_gap) & (np.hypot(d[:, 0], d[:, 1]) <= thr))

    a_idx, b_idx = finite[:-1], finite[1:]
    breaks = np.flatnonzero(~joins(a_idx, b_idx, b_idx - a_idx)) + 1
    groups = [g.tolist() for g in np.split(finite, breaks)]
    if cfg.full_circle and len(groups) > 1:
        last, first = groups[-1][-1], groups[0][0]
        if joins(np.array([last]), np.array([first]), np.array([first + cfg.beams - last]))[0]:
            groups[0] = groups.pop() + groups[0]
    elif cfg.full_circle and len(groups) == 1 and finite.size > 1:
        # one cluster all around: start it after its largest internal gap so it reads in order
        idx = groups[0]
        gaps = np.diff(np.r_[idx, idx[0] + cfg.beams])
        cut = int(np.argmax(gaps)) + 1
        groups[0] = idx[cut:] + idx[:cut]
    out = []
    for g in groups:
        if len(g) < p.min_points:
            continue
        ii = np.asarray(g, dtype=np.int64)
        out.append(Cluster(indices=ii, points=pts[ii], ranges=r[ii]))
    return out
