"""Obstacles from one robot's scan clusters, in the robot's own frame (compiled).

Every cluster that is not a tracked robot is an obstacle. Its outline is fitted as

* a **circle** (algebraic least squares, Kåsa, refined by geometric Gauss–Newton) when that fits
  clearly better than a straight line, the radius is plausible and the circle bulges toward the
  robot (its centre is beyond the returns);
* otherwise a **polyline**: the points are split recursively at the point farthest from the chord
  (iterative end-point fit) while it deviates more than a range-scaled tolerance, neighbouring
  pieces are merged back when their joint line fits within half the tolerance, and every piece is
  its total-least-squares segment spanning the piece's returns. A straight wall stays one segment;
  a polygon corner gives two;
* one or two returns, or a cluster beyond ``fit_range``, give a **point** (the closest return).

The obstacle's closest point to the robot is the closest point of the fitted outline to the origin
(:func:`obstacle_closest`), and ``away = robot − closest = −closest`` is what
:func:`omniform.control.reactive.terms.avoidance_input` takes. A polyline can face the robot with
several surfaces — a wall and a disc that touch, the two walls of a corner, seen as one cluster —
and then each of them gives its closest point (:func:`obstacle_points`), as ideal sensing gives
one per obstacle: with only the nearest, a robot pressed into the corner between a wall and a
disc was blind to the disc and touched it with the safety filter on (docs/perception.md).
``perception.slots.slot_blocked`` asks whether a point lies inside a seen obstacle with the same
fits (the ROS 2 agent's unreachable-goal check).

The fits are :mod:`omniform.perception.outline`'s. Points are (n, 2) arrays in the robot frame (m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.outline import fit_circle, fit_line, polyline_minima
from omniform.perception.params import (
    OP_CIRCLE_RATIO,
    OP_FIT_RANGE,
    OP_MAX_R,
    OP_MIN_CIRCLE_POINTS,
    OP_TOL_MIN,
    OP_TOL_REL,
)

__all__ = ["closest_obstacles", "moved_away", "moved_away_rows", "obstacle_closest", "obstacle_points"]


@njit(cache=True, nogil=True, error_model="numpy")
def obstacle_points(pts: np.ndarray, ranges: np.ndarray, prm: np.ndarray, out: np.ndarray) -> int:
    """The points of one obstacle cluster's fitted outline that the robot must keep away from
    (module docstring): its closest point to the robot in ``out[0]``, then, where the outline is a
    polyline with several surfaces facing the robot (a concave corner, a wall and a disc that
    touch), the closest point of each other one (:func:`polyline_minima`); returns their count.

    Args:
        pts: (n, 2) returns in the robot frame (m), in scan order.
        ranges: (n,) their ranges (m); the split tolerance grows with them.
        prm: obstacle parameters (``OP_*`` positions).
        out: (≥ n, 2) output rows (x, y) in m.
    """
    n = pts.shape[0]
    kn = 0
    dn = np.inf  # the squared distance first: one square root per cluster, not per return
    for k in range(n):
        d = pts[k, 0] * pts[k, 0] + pts[k, 1] * pts[k, 1]
        if d < dn:
            dn = d
            kn = k
    dn = math.sqrt(dn)
    out[0, 0] = pts[kn, 0]
    out[0, 1] = pts[kn, 1]
    if n < 3 or dn > prm[OP_FIT_RANGE]:
        return 1
    tol = np.empty(n)
    slack = 0.0
    for k in range(n):
        tol[k] = max(prm[OP_TOL_MIN], prm[OP_TOL_REL] * ranges[k])
        slack = max(slack, tol[k])
    poly = np.empty((n, 2))
    count, poly_rms = polyline_minima(pts, tol, slack, poly)
    qx = poly[0, 0]
    qy = poly[0, 1]
    if n >= prm[OP_MIN_CIRCLE_POINTS]:
        line_rms = fit_line(pts, 0, n - 1)[4]
        cx, cy, r, c_rms = fit_circle(pts, 10)
        cn = math.hypot(cx, cy)
        plausible = 0.0 < r <= prm[OP_MAX_R] and cn > dn
        if plausible and c_rms < prm[OP_CIRCLE_RATIO] * line_rms and c_rms <= 1.5 * poly_rms + 1e-3:
            qx = cx * (1.0 - r / cn)
            qy = cy * (1.0 - r / cn)
            count = 1  # a circle has one closest point
    # the fitted closest point must be as far as the closest return (within the fit's noise): a
    # bad fit never makes the obstacle look farther away than it was measured, nor nearer — a
    # circle fitted to a few returns of a wall seen at a grazing angle can pass through the robot
    if abs(math.hypot(qx, qy) - dn) > slack:
        return 1
    out[0, 0] = qx
    out[0, 1] = qy
    for c in range(1, count):
        out[c, 0] = poly[c, 0]
        out[c, 1] = poly[c, 1]
    return count


@njit(cache=True, nogil=True, error_model="numpy")
def obstacle_closest(pts: np.ndarray, ranges: np.ndarray, prm: np.ndarray) -> tuple[float, float]:
    """Closest point (x, y) to the robot of the fitted outline of one obstacle cluster: the first
    of :func:`obstacle_points`. Arguments as there."""
    out = np.empty((max(pts.shape[0], 1), 2))
    obstacle_points(pts, ranges, prm, out)
    return out[0, 0], out[0, 1]


@njit(cache=True, nogil=True, error_model="numpy")
def closest_obstacles(
    pts: np.ndarray, rr: np.ndarray, start: np.ndarray, nc: int, is_robot: np.ndarray, op: np.ndarray,
    closest: np.ndarray,
) -> int:
    """The closest points of every obstacle cluster's outline (:func:`obstacle_points`: one per
    surface facing the robot), nearest first (ties in cluster order).

    A cluster whose nearest return is its first or last one in scan order is seen only up to an
    edge — an occluder, a wall end, returns too sparse at a grazing angle to join the next ones —
    so its closest point is the edge of what the scan shows, not the obstacle's closest point, and
    it slides along the obstacle as the robot moves: its third column (where ``closest`` has one)
    is 1 for such an *edge* point, whose motion says nothing about the obstacle's velocity (the
    safety filter takes it as static, docs/safety.md), 0 otherwise (and for the other surfaces'
    points, each the foot of a perpendicular inside what the scan shows).

    Args:
        pts: (f, 2) the clustered returns in scan order (robot frame, m), rr (f,) their ranges;
            cluster k is pts[start[k]:start[k + 1]], nc clusters.
        is_robot: (nc,) clusters that are tracked robots, not obstacles.
        op: outline fitting parameters (``OP_*`` positions).
        closest: (M, 2) or (M, 3) output: the first min(M, count) closest points (x, y), and with
            three columns the edge flag.

    Returns:
        The number of obstacle points (all of them, also those beyond M).
    """
    m_max = closest.shape[0]
    flags = closest.shape[1] > 2
    f = start[nc] if nc > 0 else 0
    q = np.empty((4, max(f, 1)))
    qx = q[0]
    qy = q[1]
    qd = q[2]
    qe = q[3]
    own = np.empty((max(f, 1), 2))
    n_obs = 0
    for k in range(nc):
        if is_robot[k]:
            continue
        a = start[k]
        b = start[k + 1]
        count = obstacle_points(pts[a:b], rr[a:b], op, own)
        near = a
        for j in range(a + 1, b):
            if rr[j] < rr[near]:
                near = j
        edge = 1.0 if near == a or near == b - 1 else 0.0
        for c in range(count):
            x = own[c, 0]
            y = own[c, 1]
            d = math.hypot(x, y)
            pos = n_obs
            while pos > 0 and qd[pos - 1] > d:  # insertion sort keeps ties in cluster order
                qx[pos] = qx[pos - 1]
                qy[pos] = qy[pos - 1]
                qd[pos] = qd[pos - 1]
                qe[pos] = qe[pos - 1]
                pos -= 1
            qx[pos] = x
            qy[pos] = y
            qd[pos] = d
            qe[pos] = edge if c == 0 else 0.0
            n_obs += 1
    for m in range(min(m_max, n_obs)):
        closest[m, 0] = qx[m]
        closest[m, 1] = qy[m]
        if flags:
            closest[m, 2] = qe[m]
    return n_obs


#: the least gap (m) :func:`moved_away` leaves a half-plane's row, so that its direction stays
#: the outward normal when the robot has reached the plane
MIN_GAP = 1e-6


@njit(cache=True, inline="always", error_model="numpy")
def moved_away(ax: float, ay: float, mx: float, my: float, edge: bool) -> tuple[float, float]:
    """A scan's obstacle row p − q (ax, ay) after the robot moved by (mx, my) since the scan (world
    axes, m), for the controller between scans.

    A closest point of an outline stands for the obstacle's supporting half-plane there, the line
    through q normal to n = (p − q)/‖p − q‖: a convex obstacle lies beyond it, and a wall is it. So
    the row becomes n·(n·(p − q + m)), the robot's gap to that line: exact along a wall (whose
    closest point slides with the robot), a lower bound of the gap to any convex obstacle, floored
    at ``MIN_GAP`` so that it keeps pointing outward. Moving the point itself instead (p − q + m)
    gives an upper bound, which let a robot sliding along a wall between two scans close on it
    (docs/perception.md). An ``edge`` point (the end of what the scan shows) is no closest point
    of the obstacle: it moves as a point.
    """
    x = ax + mx
    y = ay + my
    n2 = ax * ax + ay * ay
    if edge or n2 <= 0.0:
        return x, y
    nrm = math.sqrt(n2)
    gap = max((ax * x + ay * y) / nrm, MIN_GAP)
    return ax / nrm * gap, ay / nrm * gap


@njit(cache=True, nogil=True, error_model="numpy")
def moved_away_rows(away: np.ndarray, edge: np.ndarray, mx: float, my: float) -> np.ndarray:
    """(M, 2): :func:`moved_away` of every row of ``away`` (M, 2) with its flag of ``edge`` (M,)."""
    out = np.empty_like(away)
    for m in range(away.shape[0]):
        out[m, 0], out[m, 1] = moved_away(away[m, 0], away[m, 1], mx, my, edge[m])
    return out
