"""Whether a point lies inside an obstacle seen in one scan (compiled): the ROS 2 agent's check that
its goal slot is not inside an obstacle (``unreachable``), with the outline fits of
:mod:`omniform.perception.obstacles`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.clustering import scan_clusters
from omniform.perception.outline import fit_circle, fit_line, polyline_closest
from omniform.perception.params import (
    OP_CIRCLE_RATIO,
    OP_FIT_RANGE,
    OP_MAX_R,
    OP_MIN_CIRCLE_POINTS,
    OP_TOL_MIN,
    OP_TOL_REL,
)

__all__ = ["slot_blocked"]


@njit(cache=True, nogil=True, error_model="numpy")
def _outline_blocks(
    pts: np.ndarray, rr: np.ndarray, op: np.ndarray, gx: float, gy: float, margin: float
) -> bool:
    """Whether (gx, gy) is inside one obstacle cluster's fitted outline (the shape
    :func:`obstacle_closest` chooses): inside its circle + margin when the fit chose a circle, else
    within ``margin`` of a return."""
    n = pts.shape[0]
    dn = np.inf
    near = np.inf
    for k in range(n):
        dn = min(dn, math.hypot(pts[k, 0], pts[k, 1]))
        near = min(near, math.hypot(pts[k, 0] - gx, pts[k, 1] - gy))
    by_points = near < margin
    if n < 3 or dn > op[OP_FIT_RANGE] or n < op[OP_MIN_CIRCLE_POINTS]:
        return by_points  # a point or a polyline
    cx, cy, r, c_rms = fit_circle(pts, 10)
    inside = math.hypot(gx - cx, gy - cy) < r + margin
    if inside == by_points:
        return inside  # the same answer whichever shape the fit chose
    # otherwise decide the shape as obstacle_closest does (the polyline fit is the expensive part)
    if not (0.0 < r <= op[OP_MAX_R] and math.hypot(cx, cy) > dn):
        return by_points
    line_rms = fit_line(pts, 0, n - 1)[4]
    if not c_rms < op[OP_CIRCLE_RATIO] * line_rms:
        return by_points
    tol = np.empty(n)
    for k in range(n):
        tol[k] = max(op[OP_TOL_MIN], op[OP_TOL_REL] * rr[k])
    poly_rms = polyline_closest(pts, tol)[2]
    return inside if c_rms <= 1.5 * poly_rms + 1e-3 else by_points


@njit(cache=True, nogil=True, error_model="numpy")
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

    The scan is validated and clustered as by the perception pipeline (so cluster indices agree
    with the tracks' ``cluster_of``); the clusters in ``robot_clusters`` (tracked neighbours,
    −1 = none) are not obstacles.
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
