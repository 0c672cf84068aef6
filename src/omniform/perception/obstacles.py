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
:func:`omniform.control.reactive.terms.avoidance_input` takes. ``perception.slots.slot_blocked``
asks whether a point lies inside a seen obstacle with the same fits (the ROS 2 agent's
unreachable-goal check).

The 2×2 and 3×3 linear algebra is written out (no LAPACK calls): a scan has tens of clusters and
the per-call overhead of LAPACK would dominate. Points are (n, 2) arrays in the robot frame (m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.params import (
    OP_CIRCLE_RATIO,
    OP_FIT_RANGE,
    OP_MAX_R,
    OP_MIN_CIRCLE_POINTS,
    OP_TOL_MIN,
    OP_TOL_REL,
)

__all__ = ["closest_obstacles", "obstacle_closest"]


@njit(cache=True, nogil=True, error_model="numpy")
def _line(pts: np.ndarray, a: int, b: int) -> tuple[float, float, float, float, float]:
    """Total-least-squares segment of pts[a..b] (inclusive): (x0, y0, x1, y1, rms).

    The segment lies on the principal axis of the 2×2 scatter matrix (closed form) and spans the
    points' projections; the RMS is measured along the minor axis directly (the smallest singular
    value / √n, without the cancellation of λ_min).
    """
    n = b - a + 1
    mx = 0.0
    my = 0.0
    for k in range(a, b + 1):
        mx += pts[k, 0]
        my += pts[k, 1]
    mx /= n
    my /= n
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for k in range(a, b + 1):
        qx = pts[k, 0] - mx
        qy = pts[k, 1] - my
        sxx += qx * qx
        sxy += qx * qy
        syy += qy * qy
    th = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    ux = math.cos(th)
    uy = math.sin(th)
    tmin = np.inf
    tmax = -np.inf
    sq = 0.0
    for k in range(a, b + 1):
        qx = pts[k, 0] - mx
        qy = pts[k, 1] - my
        t = qx * ux + qy * uy
        tmin = min(tmin, t)
        tmax = max(tmax, t)
        w = -qx * uy + qy * ux
        sq += w * w
    rms = math.sqrt(sq / n)
    return mx + tmin * ux, my + tmin * uy, mx + tmax * ux, my + tmax * uy, rms


@njit(cache=True, inline="always", error_model="numpy")
def _closest_on_segment(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float]:
    ex = x1 - x0
    ey = y1 - y0
    den = ex * ex + ey * ey
    t = 0.0
    if den > 0.0:
        t = min(1.0, max(0.0, -(x0 * ex + y0 * ey) / den))
    return x0 + t * ex, y0 + t * ey


@njit(cache=True, nogil=True, error_model="numpy")
def _median(v: np.ndarray, a: int, b: int, scratch: np.ndarray) -> float:
    """Median of v[a..b] (inclusive), as ``np.median`` gives it (the mean of the two middle values
    of an even count, (lo + hi) / 2), sorted by insertion in ``scratch`` (≥ b − a + 1): the pieces
    are a few dozen returns, and np.median would allocate a copy per call."""
    n = b - a + 1
    for k in range(n):
        x = v[a + k]
        j = k
        while j > 0 and scratch[j - 1] > x:
            scratch[j] = scratch[j - 1]
            j -= 1
        scratch[j] = x
    half = n >> 1
    if n & 1:
        return scratch[half]
    return (scratch[half - 1] + scratch[half]) / 2


@njit(cache=True, nogil=True, error_model="numpy")
def _polyline_closest(pts: np.ndarray, tol: np.ndarray) -> tuple[float, float, float]:
    """(x, y, rms): the closest point to the origin of the split-and-merge polyline of ``pts``
    (n, 2), split tolerance ``tol`` (n,) in m per point, and the RMS residual of the returns."""
    n = pts.shape[0]
    # iterative end-point fit; the stack is processed left subtree first, so the pieces come out
    # in scan order, as the merge below needs
    work = np.empty((4, n), dtype=np.int64)
    stack_a = work[0]
    stack_b = work[1]
    piece_a = work[2]
    piece_b = work[3]
    top = 0
    stack_a[0] = 0
    stack_b[0] = n - 1
    top = 1
    n_pieces = 0
    while top > 0:
        top -= 1
        a = stack_a[top]
        b = stack_b[top]
        if b - a < 2:
            piece_a[n_pieces] = a
            piece_b[n_pieces] = b
            n_pieces += 1
            continue
        ex = pts[b, 0] - pts[a, 0]
        ey = pts[b, 1] - pts[a, 1]
        en = math.hypot(ex, ey)
        inv_en = 1.0 / en if en > 1e-12 else 0.0
        best = -np.inf
        kbest = a + 1
        dbest = 0.0
        for k in range(a + 1, b):
            sx = pts[k, 0] - pts[a, 0]
            sy = pts[k, 1] - pts[a, 1]
            dev = abs(sx * ey - sy * ex) * inv_en if en > 1e-12 else math.hypot(sx, sy)
            if dev - tol[k] > best:
                best = dev - tol[k]
                kbest = k
                dbest = dev
        if dbest > tol[kbest]:
            stack_a[top] = kbest
            stack_b[top] = b
            stack_a[top + 1] = a
            stack_b[top + 1] = kbest
            top += 2
        else:
            piece_a[n_pieces] = a
            piece_b[n_pieces] = b
            n_pieces += 1
    # merge neighbouring pieces whose joint line fits within half the median tolerance (in place:
    # merged piece n_m − 1 is written where piece p ≥ n_m has been read already)
    m_a = piece_a
    m_b = piece_b
    scratch = np.empty(n)
    m_a[0] = piece_a[0]
    m_b[0] = piece_b[0]
    n_m = 1
    for p in range(1, n_pieces):
        a0 = m_a[n_m - 1]
        b = piece_b[p]
        rms = _line(pts, a0, b)[4]
        if rms <= 0.5 * _median(tol, a0, b, scratch):
            m_b[n_m - 1] = b
        else:
            m_a[n_m] = piece_a[p]
            m_b[n_m] = b
            n_m += 1
    best_d = np.inf
    bx = 0.0
    by = 0.0
    sq = 0.0
    for p in range(n_m):
        x0, y0, x1, y1, rms = _line(pts, m_a[p], m_b[p])
        sq += rms * rms * (m_b[p] - m_a[p] + 1)
        qx, qy = _closest_on_segment(x0, y0, x1, y1)
        d = math.hypot(qx, qy)
        if d < best_d:
            best_d = d
            bx = qx
            by = qy
    return bx, by, math.sqrt(sq / n)


@njit(cache=True, nogil=True, error_model="numpy")
def _solve3(m: np.ndarray, v: np.ndarray) -> bool:
    """Solve m x = v in place (x in v) by Gaussian elimination with partial pivoting; False if singular."""
    for c in range(3):
        piv = c
        for r in range(c + 1, 3):
            if abs(m[r, c]) > abs(m[piv, c]):
                piv = r
        if m[piv, c] == 0.0:
            return False
        if piv != c:
            for k in range(3):
                m[c, k], m[piv, k] = m[piv, k], m[c, k]
            v[c], v[piv] = v[piv], v[c]
        for r in range(c + 1, 3):
            f = m[r, c] / m[c, c]
            for k in range(c, 3):
                m[r, k] -= f * m[c, k]
            v[r] -= f * v[c]
    for c in range(2, -1, -1):
        s = v[c]
        for k in range(c + 1, 3):
            s -= m[c, k] * v[k]
        v[c] = s / m[c, c]
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def _kasa(pts: np.ndarray, mx: float, my: float) -> tuple[float, float, float]:
    """(cx, cy, r²) of the algebraic (Kåsa) circle through ``pts`` relative to their mean (mx, my):
    least squares of [q, 1]·sol = ‖q‖² via the normal equations; r² = 0 when degenerate."""
    n = pts.shape[0]
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    sx = 0.0
    sy = 0.0
    bx = 0.0
    by = 0.0
    bb = 0.0
    for k in range(n):
        qx = pts[k, 0] - mx
        qy = pts[k, 1] - my
        bq = qx * qx + qy * qy
        sxx += qx * qx
        sxy += qx * qy
        syy += qy * qy
        sx += qx
        sy += qy
        bx += qx * bq
        by += qy * bq
        bb += bq
    m = np.empty((3, 3))
    v = np.empty(3)
    m[0, 0] = sxx
    m[0, 1] = sxy
    m[0, 2] = sx
    m[1, 0] = sxy
    m[1, 1] = syy
    m[1, 2] = sy
    m[2, 0] = sx
    m[2, 1] = sy
    m[2, 2] = n
    v[0] = bx
    v[1] = by
    v[2] = bb
    det2 = m[0, 0] * m[1, 1] - m[0, 1] * m[0, 1]
    # collinear returns (rank-deficient to a least-squares solver's cutoff): no circle
    if not det2 > 1e-20 * sxx * syy or sxx * syy == 0.0:
        return 0.0, 0.0, 0.0
    if not _solve3(m, v):
        return 0.0, 0.0, 0.0
    cx = v[0] / 2.0
    cy = v[1] / 2.0
    return cx, cy, v[2] + cx * cx + cy * cy


@njit(cache=True, nogil=True, error_model="numpy")
def _gauss_newton_step(
    pts: np.ndarray, mx: float, my: float, cx: float, cy: float, r: float, jm: np.ndarray, g: np.ndarray
) -> bool:
    """One Gauss–Newton step on the residuals ‖q_k − c‖ − r (q = pts − mean): the step (dcx, dcy,
    dr) into ``g`` (3,), ``jm`` (3, 3) scratch; False if the normal equations are singular."""
    n = pts.shape[0]
    # JᵀJ with rows J_k = (−d_x/‖d‖, −d_y/‖d‖, −1)
    a11 = 1e-12
    a12 = 0.0
    a13 = 0.0
    a22 = 1e-12
    a23 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    for k in range(n):
        dx = pts[k, 0] - mx - cx
        dy = pts[k, 1] - my - cy
        dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
        inv = 1.0 / dist
        res = dist - r
        jx = -dx * inv
        jy = -dy * inv
        a11 += jx * jx
        a12 += jx * jy
        a13 -= jx
        a22 += jy * jy
        a23 -= jy
        g1 -= jx * res
        g2 -= jy * res
        g3 += res
    jm[0, 0] = a11
    jm[0, 1] = a12
    jm[0, 2] = a13
    jm[1, 0] = a12
    jm[1, 1] = a22
    jm[1, 2] = a23
    jm[2, 0] = a13
    jm[2, 1] = a23
    jm[2, 2] = n + 1e-12
    g[0] = g1
    g[1] = g2
    g[2] = g3
    return _solve3(jm, g)


@njit(cache=True, nogil=True, error_model="numpy")
def _circle(pts: np.ndarray, iterations: int) -> tuple[float, float, float, float]:
    """(cx, cy, r, rms) of the Kåsa fit refined by Gauss–Newton; rms inf if degenerate (collinear)."""
    n = pts.shape[0]
    mx = 0.0
    my = 0.0
    for k in range(n):
        mx += pts[k, 0]
        my += pts[k, 1]
    mx /= n
    my /= n
    cx, cy, r2 = _kasa(pts, mx, my)
    if not math.isfinite(r2) or r2 <= 0.0:
        return mx, my, 0.0, np.inf
    r = math.sqrt(r2)
    jm = np.empty((3, 3))
    g = np.empty(3)
    for _ in range(iterations):
        if not _gauss_newton_step(pts, mx, my, cx, cy, r, jm, g):
            break
        cx += g[0]
        cy += g[1]
        r += g[2]
        if max(abs(g[0]), abs(g[1]), abs(g[2])) < 1e-9:
            break
    sq = 0.0
    for k in range(n):
        ex = pts[k, 0] - mx - cx
        ey = pts[k, 1] - my - cy
        e = math.sqrt(ex * ex + ey * ey) - r
        sq += e * e
    rms = math.sqrt(sq / n)
    if not math.isfinite(rms) or r <= 0.0:
        return mx, my, 0.0, np.inf
    return cx + mx, cy + my, abs(r), rms


@njit(cache=True, nogil=True, error_model="numpy")
def obstacle_closest(pts: np.ndarray, ranges: np.ndarray, prm: np.ndarray) -> tuple[float, float]:
    """Closest point (x, y) to the robot of the fitted outline of one obstacle cluster (module docstring).

    Args:
        pts: (n, 2) returns in the robot frame (m), in scan order.
        ranges: (n,) their ranges (m); the split tolerance grows with them.
        prm: obstacle parameters (``OP_*`` positions).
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
    nx = pts[kn, 0]
    ny = pts[kn, 1]
    if n < 3 or dn > prm[OP_FIT_RANGE]:
        return nx, ny
    tol = np.empty(n)
    slack = 0.0
    for k in range(n):
        tol[k] = max(prm[OP_TOL_MIN], prm[OP_TOL_REL] * ranges[k])
        slack = max(slack, tol[k])
    qx, qy, poly_rms = _polyline_closest(pts, tol)
    if n >= prm[OP_MIN_CIRCLE_POINTS]:
        line_rms = _line(pts, 0, n - 1)[4]
        cx, cy, r, c_rms = _circle(pts, 10)
        cn = math.hypot(cx, cy)
        plausible = 0.0 < r <= prm[OP_MAX_R] and cn > dn
        if plausible and c_rms < prm[OP_CIRCLE_RATIO] * line_rms and c_rms <= 1.5 * poly_rms + 1e-3:
            qx = cx * (1.0 - r / cn)
            qy = cy * (1.0 - r / cn)
    # the fitted closest point must be as far as the closest return (within the fit's noise): a
    # bad fit never makes the obstacle look farther away than it was measured, nor nearer — a
    # circle fitted to a few returns of a wall seen at a grazing angle can pass through the robot
    if abs(math.hypot(qx, qy) - dn) > slack:
        return nx, ny
    return qx, qy


@njit(cache=True, nogil=True, error_model="numpy")
def closest_obstacles(
    pts: np.ndarray, rr: np.ndarray, start: np.ndarray, nc: int, is_robot: np.ndarray, op: np.ndarray,
    closest: np.ndarray,
) -> int:
    """The closest point of every obstacle cluster's outline, nearest first (ties in cluster order).

    A cluster whose nearest return is its first or last one in scan order is seen only up to an
    edge — an occluder, a wall end, returns too sparse at a grazing angle to join the next ones —
    so its closest point is the edge of what the scan shows, not the obstacle's closest point, and
    it slides along the obstacle as the robot moves: its third column (where ``closest`` has one)
    is 1 for such an *edge* point, whose motion says nothing about the obstacle's velocity (the
    safety filter takes it as static, docs/safety.md), 0 otherwise.

    Args:
        pts: (f, 2) the clustered returns in scan order (robot frame, m), rr (f,) their ranges;
            cluster k is pts[start[k]:start[k + 1]], nc clusters.
        is_robot: (nc,) clusters that are tracked robots, not obstacles.
        op: outline fitting parameters (``OP_*`` positions).
        closest: (M, 2) or (M, 3) output: the first min(M, count) closest points (x, y), and with
            three columns the edge flag.

    Returns:
        The number of obstacle clusters (all of them, also those beyond M).
    """
    m_max = closest.shape[0]
    flags = closest.shape[1] > 2
    q = np.empty((4, nc))
    qx = q[0]
    qy = q[1]
    qd = q[2]
    qe = q[3]
    n_obs = 0
    for k in range(nc):
        if is_robot[k]:
            continue
        x, y = obstacle_closest(pts[start[k] : start[k + 1]], rr[start[k] : start[k + 1]], op)
        d = math.hypot(x, y)
        near = start[k]
        for j in range(start[k] + 1, start[k + 1]):
            if rr[j] < rr[near]:
                near = j
        e = 1.0 if near == start[k] or near == start[k + 1] - 1 else 0.0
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
        qe[pos] = e
        n_obs += 1
    for m in range(min(m_max, n_obs)):
        closest[m, 0] = qx[m]
        closest[m, 1] = qy[m]
        if flags:
            closest[m, 2] = qe[m]
    return n_obs
