"""Compiled (numba) versions of the per-cluster fits of the perception library.

Each function mirrors one pure-numpy function, so the batched path of :mod:`.fast` gives the same
results as :func:`omniform.perception.pipeline.perceive` (to rounding):

* :func:`known_circle` — :func:`omniform.perception.neighbours.fit_known_circle`;
* :func:`obstacle_closest` — the closest point of
  :func:`omniform.perception.obstacles.fit_obstacle` (polyline by iterative end-point fit, or a
  circle when it fits clearly better);
* :func:`assign` — the minimum-cost assignment of ``scipy.optimize.linear_sum_assignment``.

The 2×2 and 3×3 linear algebra is written out (no LAPACK calls): a scan has tens of clusters and
the per-call overhead of LAPACK would dominate. Points are (n, 2) arrays in the robot frame (m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["assign", "known_circle", "obstacle_closest"]

# positions in the obstacle parameter vector (see fast.obstacle_param_vector)
OP_CIRCLE_RATIO, OP_MAX_R, OP_TOL_MIN, OP_TOL_REL, OP_MIN_CIRCLE_POINTS, OP_FIT_RANGE, N_OP = range(7)


@njit(cache=True, error_model="numpy")
def known_circle(pts: np.ndarray, radius: float, iterations: int) -> tuple[float, float]:
    """Centre of the circle of known ``radius`` through ``pts`` (Gauss–Newton, as ``fit_known_circle``)."""
    n = pts.shape[0]
    mx = 0.0
    my = 0.0
    for k in range(n):
        mx += pts[k, 0]
        my += pts[k, 1]
    mx /= n
    my /= n
    nm = math.hypot(mx, my)
    c0x = mx
    c0y = my
    if nm > 1e-12:
        c0x = mx + radius * mx / nm
        c0y = my + radius * my / nm
    if n < 2 or radius <= 0.0:
        return c0x, c0y
    cx = c0x
    cy = c0y
    for _ in range(iterations):
        # normal equations of the residuals ‖p_k − c‖ − r: A = JᵀJ + 1e-9 I, g = −Jᵀres
        a11 = 1e-9
        a12 = 0.0
        a22 = 1e-9
        g1 = 0.0
        g2 = 0.0
        for k in range(n):
            dx = pts[k, 0] - cx
            dy = pts[k, 1] - cy
            dist = math.hypot(dx, dy)
            if dist < 1e-12:
                dist = 1e-12
            res = dist - radius
            jx = -dx / dist
            jy = -dy / dist
            a11 += jx * jx
            a12 += jx * jy
            a22 += jy * jy
            g1 -= jx * res
            g2 -= jy * res
        det = a11 * a22 - a12 * a12
        sx = (a22 * g1 - a12 * g2) / det
        sy = (a11 * g2 - a12 * g1) / det
        cx += sx
        cy += sy
        if math.hypot(sx, sy) < 1e-7:
            break
    # a diverged fit falls back to the start value
    if not (math.isfinite(cx) and math.isfinite(cy)) or math.hypot(cx - c0x, cy - c0y) > 2.0 * radius:
        return c0x, c0y
    return cx, cy


@njit(cache=True, error_model="numpy")
def _line(pts: np.ndarray, a: int, b: int) -> tuple[float, float, float, float, float]:
    """Total-least-squares segment of pts[a..b] (inclusive): (x0, y0, x1, y1, rms), as ``fit_line``.

    The principal axis of the 2×2 scatter matrix in closed form; the RMS is measured along the
    minor axis directly (as the smallest singular value / √n, without the cancellation of λ_min).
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


@njit(cache=True, error_model="numpy")
def _polyline_closest(pts: np.ndarray, tol: np.ndarray) -> tuple[float, float, float]:
    """Closest point to the origin of the split-and-merge polyline of ``pts``, and its RMS
    (as ``fit_polyline`` + ``_closest_on_segments``)."""
    n = pts.shape[0]
    # iterative end-point fit; the stack is processed left subtree first, so the pieces come out
    # in scan order (as after the sort in fit_polyline)
    stack_a = np.empty(n, dtype=np.int64)
    stack_b = np.empty(n, dtype=np.int64)
    piece_a = np.empty(n, dtype=np.int64)
    piece_b = np.empty(n, dtype=np.int64)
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
        best = -np.inf
        kbest = a + 1
        dbest = 0.0
        for k in range(a + 1, b):
            sx = pts[k, 0] - pts[a, 0]
            sy = pts[k, 1] - pts[a, 1]
            dev = abs(sx * ey - sy * ex) / en if en > 1e-12 else math.hypot(sx, sy)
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
    # merge neighbouring pieces whose joint line fits within half the median tolerance
    m_a = np.empty(n_pieces, dtype=np.int64)
    m_b = np.empty(n_pieces, dtype=np.int64)
    m_a[0] = piece_a[0]
    m_b[0] = piece_b[0]
    n_m = 1
    for p in range(1, n_pieces):
        a0 = m_a[n_m - 1]
        b = piece_b[p]
        rms = _line(pts, a0, b)[4]
        if rms <= 0.5 * np.median(tol[a0 : b + 1]):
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _circle(pts: np.ndarray, iterations: int) -> tuple[float, float, float, float]:
    """(cx, cy, r, rms) of the Kåsa fit refined by Gauss–Newton (as ``fit_circle``); rms inf if degenerate."""
    n = pts.shape[0]
    mx = 0.0
    my = 0.0
    for k in range(n):
        mx += pts[k, 0]
        my += pts[k, 1]
    mx /= n
    my /= n
    # algebraic fit: least squares of [q, 1]·sol = ‖q‖² via the normal equations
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
    # collinear returns (rank-deficient to lstsq's cutoff): no circle
    if not det2 > 1e-20 * sxx * syy or sxx * syy == 0.0:
        return mx, my, 0.0, np.inf
    if not _solve3(m, v):
        return mx, my, 0.0, np.inf
    cx = v[0] / 2.0
    cy = v[1] / 2.0
    r2 = v[2] + cx * cx + cy * cy
    if not math.isfinite(r2) or r2 <= 0.0:
        return mx, my, 0.0, np.inf
    r = math.sqrt(r2)
    jm = np.empty((3, 3))
    g = np.empty(3)
    for _ in range(iterations):
        # Gauss–Newton on ‖q_k − c‖ − r: JᵀJ with rows J_k = (−d_x/‖d‖, −d_y/‖d‖, −1)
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
            res = dist - r
            jx = -dx / dist
            jy = -dy / dist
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
        if not _solve3(jm, g):
            break
        cx += g[0]
        cy += g[1]
        r += g[2]
        if max(abs(g[0]), abs(g[1]), abs(g[2])) < 1e-9:
            break
    sq = 0.0
    for k in range(n):
        e = math.hypot(pts[k, 0] - mx - cx, pts[k, 1] - my - cy) - r
        sq += e * e
    rms = math.sqrt(sq / n)
    if not math.isfinite(rms) or r <= 0.0:
        return mx, my, 0.0, np.inf
    return cx + mx, cy + my, abs(r), rms


@njit(cache=True, error_model="numpy")
def obstacle_closest(pts: np.ndarray, ranges: np.ndarray, prm: np.ndarray) -> tuple[float, float]:
    """Closest point to the robot of the fitted outline of one obstacle cluster (as ``fit_obstacle``).

    Args:
        pts: (n, 2) returns in the robot frame, in scan order.
        ranges: (n,) their ranges.
        prm: obstacle parameters (``OP_*`` positions).
    """
    n = pts.shape[0]
    kn = 0
    dn = np.inf
    for k in range(n):
        d = math.hypot(pts[k, 0], pts[k, 1])
        if d < dn:
            dn = d
            kn = k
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
    # as far as the closest return within the fit's tolerance (never farther, never nearer)
    if abs(math.hypot(qx, qy) - dn) > slack:
        return nx, ny
    return qx, qy


@njit(cache=True, error_model="numpy")
def assign(cost: np.ndarray) -> np.ndarray:
    """Minimum-cost assignment of a (R, C) matrix: (R,) column of each row, −1 if unassigned.

    Shortest augmenting paths with potentials (the Hungarian method, O(R²C)); with R > C the
    transpose is solved. Assigns min(R, C) pairs, like ``linear_sum_assignment``.
    """
    rows, cols = cost.shape
    out = -np.ones(rows, dtype=np.int64)
    if rows == 0 or cols == 0:
        return out
    tr = rows > cols
    a = cost.T.copy() if tr else cost
    n, m = a.shape  # n <= m
    u = np.zeros(n + 1)
    v = np.zeros(m + 1)
    p = np.zeros(m + 1, dtype=np.int64)  # p[j]: row (1-based) matched to column j, 0 = free
    way = np.zeros(m + 1, dtype=np.int64)
    minv = np.empty(m + 1)
    used = np.empty(m + 1, dtype=np.bool_)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv[:] = np.inf
        used[:] = False
        while True:
            used[j0] = True
            i0 = p[j0]
            delta = np.inf
            j1 = 0
            for j in range(1, m + 1):
                if not used[j]:
                    cur = a[i0 - 1, j - 1] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while True:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
            if j0 == 0:
                break
    for j in range(1, m + 1):
        if p[j] > 0:
            if tr:
                out[j - 1] = p[j] - 1
            else:
                out[p[j] - 1] = j - 1
    return out
