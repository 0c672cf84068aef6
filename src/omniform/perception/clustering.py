"""Scan validation and clustering of one lidar scan in the robot's own frame (compiled).

Works on simulated scans and on real ``sensor_msgs/LaserScan`` ranges alike (see
:class:`~omniform.perception.lidar.LidarConfig` for how a message maps to the lidar geometry).

* Validation: NaN, negative, zero and out-of-range readings are no return (``inf``); a scan of the
  wrong shape is a :class:`ScanError` (:func:`read_scan`).
* Clustering: consecutive returns a < b join one cluster when at most ``max_gap`` inf beams lie
  between them and ``‖p_a − p_b‖ ≤ max(jump_min, jump_factor·(b − a)·Δθ·r) + noise_rel·r`` with
  ``r = max(r_a, r_b)``; on a full-circle lidar the last cluster continues into the first when they
  meet that test across the ±180° seam.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.params import (
    CP_FULL,
    CP_INC,
    CP_JUMP_FACTOR,
    CP_JUMP_MIN,
    CP_MAX_GAP,
    CP_MAX_R,
    CP_MIN_POINTS,
    CP_MIN_R,
    CP_NOISE_REL,
)

__all__ = ["ScanError", "read_scan", "scan_clusters"]


class ScanError(ValueError):
    """A scan that cannot be interpreted (wrong number of beams, not one-dimensional, not numbers)."""


def read_scan(ranges: object, beams: int) -> np.ndarray:
    """One scan as a contiguous float64 (beams,) array, not copied when it already is one.

    Args:
        ranges: (beams,) numbers in m (a list or array; a ROS ``LaserScan.ranges``). An empty scan
            is "no data": every beam no return.
        beams: the number of beams the lidar produces.

    Raises:
        ScanError: the scan is not numbers, not one-dimensional, or has another number of beams.
    """
    try:
        r = np.ascontiguousarray(ranges, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ScanError(f"scan ranges are not numbers: {exc}") from exc
    if r.ndim != 1:
        raise ScanError(f"a scan must be one-dimensional (beams,), got shape {r.shape}")
    if r.size == 0:
        return np.full(beams, np.inf)
    if r.size != beams:
        raise ScanError(
            f"scan has {r.size} beams but the lidar is configured for {beams}; "
            "check LidarConfig.beams against the driver's angle_increment"
        )
    return r


@njit(cache=True, inline="always", error_model="numpy")
def _joins(r: np.ndarray, px: np.ndarray, py: np.ndarray, a: int, b: int, steps: int, cp: np.ndarray) -> bool:
    """Whether returns a and b (``steps`` beams apart) belong to one cluster (the module's rule)."""
    if steps - 1 > cp[CP_MAX_GAP]:
        return False
    far = max(r[a], r[b])
    thr = max(cp[CP_JUMP_MIN], cp[CP_JUMP_FACTOR] * steps * cp[CP_INC] * far) + cp[CP_NOISE_REL] * far
    dx = px[a] - px[b]
    dy = py[a] - py[b]
    return dx * dx + dy * dy <= thr * thr


@njit(cache=True, nogil=True, error_model="numpy")
def _clusters(
    r: np.ndarray, px: np.ndarray, py: np.ndarray, cp: np.ndarray, order: np.ndarray, start: np.ndarray
) -> int:
    """Cluster a validated scan; cluster k's beams are order[start[k]:start[k+1]]. Returns the count."""
    beams = r.shape[0]
    f = 0
    for j in range(beams):
        if math.isfinite(r[j]):
            order[f] = j
            f += 1
    if f == 0:
        return 0
    # groups of consecutive returns: gstart[g] .. gstart[g+1] in the finite list; one block of work
    # space for gstart (f + 1), the finite beams (f) and the group sizes (at most f)
    work = np.empty(3 * f + 1, dtype=np.int64)
    gstart = work[: f + 1]
    g = 0
    gstart[0] = 0
    for k in range(1, f):
        if not _joins(r, px, py, order[k - 1], order[k], order[k] - order[k - 1], cp):
            g += 1
            gstart[g] = k
    g += 1
    gstart[g] = f
    full = cp[CP_FULL] > 0.5
    fin = work[f + 1 : 2 * f + 1]
    fin[:] = order[:f]
    sizes = work[2 * f + 1 : 2 * f + 1 + g]
    if full and g > 1 and _joins(r, px, py, fin[f - 1], fin[0], fin[0] + beams - fin[f - 1], cp):
        # the last group continues into the first across the seam: it becomes cluster 0
        s_last = gstart[g - 1]
        order[: f - s_last] = fin[s_last:]
        order[f - s_last : f] = fin[:s_last]
        sizes[0] = (f - s_last) + gstart[1]
        for k in range(1, g - 1):
            sizes[k] = gstart[k + 1] - gstart[k]
        g -= 1
    else:
        for k in range(g):
            sizes[k] = gstart[k + 1] - gstart[k]
        if full and g == 1 and f > 1:
            # one cluster all around: start it after its largest internal gap
            best = -1
            cut = 0
            for k in range(f):
                nxt = fin[k + 1] if k + 1 < f else fin[0] + beams
                if nxt - fin[k] > best:
                    best = nxt - fin[k]
                    cut = k + 1
            order[: f - cut] = fin[cut:]
            order[f - cut : f] = fin[:cut]
    # drop clusters below min_points, compacting the order list
    kept = 0
    src = 0
    dst = 0
    start[0] = 0
    for k in range(g):
        n = sizes[k]
        if n >= cp[CP_MIN_POINTS]:
            for q in range(n):
                order[dst + q] = order[src + q]
            dst += n
            kept += 1
            start[kept] = dst
        src += n
    return kept


@njit(cache=True, nogil=True, error_model="numpy")
def scan_clusters(
    raw: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float, cp: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Validate and cluster one scan.

    Args:
        raw: (beams,) ranges in m as read (NaN, negative, 0 and out of range allowed).
        cos_b, sin_b: (beams,) cosine and sine of the beam angles in the body frame.
        mount_x, mount_y: the lidar's position in the body frame in m.
        cp: clustering parameters (``CP_*`` positions).

    Returns:
        ``(r, px, py, order, start, nc)``: validated ranges r (beams,) (no return = inf), the
        returns' body-frame points px, py (beams,) in m (undefined where r is inf), and nc clusters,
        cluster k made of the beams ``order[start[k]:start[k + 1]]`` in scan order.
    """
    beams = raw.shape[0]
    rxy = np.empty((3, beams))
    r = rxy[0]
    px = rxy[1]
    py = rxy[2]
    lo = cp[CP_MIN_R]  # read once: the stores below could alias cp for all the compiler knows
    hi = cp[CP_MAX_R]
    for j in range(beams):
        x = raw[j]
        if math.isnan(x) or x <= 0.0 or x < lo or (x > hi and math.isfinite(x)):
            x = np.inf
        r[j] = x
        if x < np.inf:
            px[j] = x * cos_b[j] + mount_x
            py[j] = x * sin_b[j] + mount_y
    idx = np.empty(2 * beams + 1, dtype=np.int64)
    order = idx[:beams]
    start = idx[beams:]
    nc = _clusters(r, px, py, cp, order, start)
    return r, px, py, order, start, nc
