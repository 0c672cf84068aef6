"""The outline fits of one obstacle cluster (compiled): total-least-squares segments, the
split-and-merge polyline and its closest points, the circle fit (Kåsa, refined by geometric
Gauss–Newton). :mod:`omniform.perception.obstacles` chooses between them.

The 2×2 and 3×3 linear algebra is written out (no LAPACK calls): a scan has tens of clusters and
the per-call overhead of LAPACK would dominate. Points are (n, 2) arrays in the robot frame (m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def mean_point(pts: np.ndarray, a: int, b: int) -> tuple[float, float]:
    """The mean (x, y) of pts[a..b] (inclusive; pts (n, 2)), summed in row order."""
    mx = 0.0
    my = 0.0
    for k in range(a, b + 1):
        mx += pts[k, 0]
        my += pts[k, 1]
    n = b - a + 1
    return mx / n, my / n


@njit(cache=True, inline="always", error_model="numpy")
def _symmetric3(
    m: np.ndarray, a11: float, a12: float, a13: float, a22: float, a23: float, a33: float
) -> None:
    """m (3, 3) ← [[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]] (normal equations)."""
    m[0, 0] = a11
    m[0, 1] = a12
    m[0, 2] = a13
    m[1, 0] = a12
    m[1, 1] = a22
    m[1, 2] = a23
    m[2, 0] = a13
    m[2, 1] = a23
    m[2, 2] = a33


@njit(cache=True, nogil=True, error_model="numpy")
def fit_line(pts: np.ndarray, a: int, b: int) -> tuple[float, float, float, float, float]:
    """Total-least-squares segment of pts[a..b] (inclusive): (x0, y0, x1, y1, rms).

    The segment lies on the principal axis of the 2×2 scatter matrix (closed form) and spans the
    points' projections; the RMS is measured along the minor axis directly (the smallest singular
    value / √n, without the cancellation of λ_min).
    """
    n = b - a + 1
    mx, my = mean_point(pts, a, b)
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
def _foot(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float, float]:
    """(x, y, t): the closest point of the segment (x0, y0)–(x1, y1) to the origin, and where the
    foot of the perpendicular falls along it before clamping (t ≤ 0: at the start, ≥ 1: the end)."""
    ex = x1 - x0
    ey = y1 - y0
    den = ex * ex + ey * ey
    t = -(x0 * ex + y0 * ey) / den if den > 0.0 else 0.0
    c = min(1.0, max(0.0, t))
    return x0 + c * ex, y0 + c * ey, t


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
def _pieces(pts: np.ndarray, tol: np.ndarray, work: np.ndarray) -> int:
    """The split-and-merge polyline of ``pts`` (n, 2) with split tolerance ``tol`` (n,) in m per
    point: its pieces' first and last return indices, in scan order, into ``work[2]`` and
    ``work[3]`` (``work`` (4, n) int); returns their count."""
    n = pts.shape[0]
    # iterative end-point fit; the stack is processed left subtree first, so the pieces come out
    # in scan order, as the merge below needs
    stack_a = work[0]
    stack_b = work[1]
    piece_a = work[2]
    piece_b = work[3]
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
    scratch = np.empty(n)
    n_m = 1
    for p in range(1, n_pieces):
        a0 = piece_a[n_m - 1]
        b = piece_b[p]
        rms = fit_line(pts, a0, b)[4]
        if rms <= 0.5 * _median(tol, a0, b, scratch):
            piece_b[n_m - 1] = b
        else:
            piece_a[n_m] = piece_a[p]
            piece_b[n_m] = b
            n_m += 1
    return n_m


@njit(cache=True, nogil=True, error_model="numpy")
def polyline_minima(pts: np.ndarray, tol: np.ndarray, slack: float, out: np.ndarray) -> tuple[int, float]:
    """The split-and-merge polyline of ``pts`` (n, 2) (split tolerance ``tol`` (n,), m): its closest
    point to the origin into ``out[0]`` and every other local minimum of the distance along it into
    the next rows of ``out`` (n, 2), in scan order; returns (their count, the RMS residual of the
    returns).

    The distance along a segment is least at the foot of the perpendicular from the origin, clamped
    to its ends. A local minimum along the polyline is a foot strictly inside its segment (a surface
    facing the robot), or a vertex where both segments clamp to it (an arc fitted by chords bulges
    toward the robot there). A concave outline has several: the wall and the disc of a corner they
    make together, the two walls of a room's corner. Each keeps its own point, as ideal sensing
    gives one per obstacle. Two of them count apart only if the outline between them rises more
    than ``slack`` (m) above the farther one; else the nearer stands for both (an arc split into
    pieces by the range noise has a single minimum). A minimum at the ends of what the scan shows
    is left out (only the closest point may be one: the edge of ``closest_obstacles``).
    """
    n = pts.shape[0]
    work = np.empty((4, n), dtype=np.int64)
    n_m = _pieces(pts, tol, work)
    seg = np.empty((n_m, 7))  # the ends in scan order (x0, y0, x1, y1), the foot (x, y), its distance
    side = np.empty(n_m, dtype=np.int64)  # where the foot falls on the segment in scan order
    best = 0
    sq = 0.0
    for p in range(n_m):
        x0, y0, x1, y1, rms = fit_line(pts, work[2, p], work[3, p])
        sq += rms * rms * (work[3, p] - work[2, p] + 1)
        qx, qy, t = _foot(x0, y0, x1, y1)
        d = math.hypot(qx, qy)
        side[p] = -1 if t <= 0.0 else (1 if t >= 1.0 else 0)
        a = work[2, p]
        if (x1 - pts[a, 0]) ** 2 + (y1 - pts[a, 1]) ** 2 < (x0 - pts[a, 0]) ** 2 + (y0 - pts[a, 1]) ** 2:
            x0, y0, x1, y1 = x1, y1, x0, y0  # the ends in scan order
            side[p] = -side[p]
        for c, v in enumerate((x0, y0, x1, y1, qx, qy, d)):
            seg[p, c] = v
        if d < seg[best, 6]:
            best = p
    # the minima in scan order, merged where the outline between two does not rise by the slack
    kept = work[0]
    n_k = 0
    for p in range(n_m):
        vertex = (p + 1 < n_m and side[p] == 1 and side[p + 1] == -1 and seg[p, 6] <= seg[p + 1, 6]) or (
            p > 0 and side[p] == -1 and side[p - 1] == 1 and seg[p, 6] < seg[p - 1, 6]
        )
        if not (side[p] == 0 or vertex or p == best):
            continue
        if n_k > 0:
            k = kept[n_k - 1]
            hump = math.hypot(seg[k, 2], seg[k, 3])
            for j in range(k + 1, p + 1):
                hump = max(hump, math.hypot(seg[j, 0], seg[j, 1]))
                if j < p:
                    hump = max(hump, math.hypot(seg[j, 2], seg[j, 3]))
            if hump - max(seg[k, 6], seg[p, 6]) <= slack:
                if k != best and (p == best or seg[p, 6] < seg[k, 6]):
                    kept[n_k - 1] = p
                continue
        kept[n_k] = p
        n_k += 1
    out[0, 0] = seg[best, 4]
    out[0, 1] = seg[best, 5]
    c = 1
    for q in range(n_k):
        if kept[q] != best:
            out[c, 0] = seg[kept[q], 4]
            out[c, 1] = seg[kept[q], 5]
            c += 1
    return c, math.sqrt(sq / n)


@njit(cache=True, nogil=True, error_model="numpy")
def polyline_closest(pts: np.ndarray, tol: np.ndarray) -> tuple[float, float, float]:
    """(x, y, rms): the closest point to the origin of the split-and-merge polyline of ``pts``
    (n, 2), split tolerance ``tol`` (n,) in m per point, and the RMS residual of the returns."""
    out = np.empty((pts.shape[0], 2))
    rms = polyline_minima(pts, tol, math.inf, out)[1]
    return out[0, 0], out[0, 1], rms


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
    _symmetric3(m, sxx, sxy, sx, syy, sy, n)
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
    _symmetric3(jm, a11, a12, a13, a22, a23, n + 1e-12)
    g[0] = g1
    g[1] = g2
    g[2] = g3
    return _solve3(jm, g)


@njit(cache=True, nogil=True, error_model="numpy")
def fit_circle(pts: np.ndarray, iterations: int) -> tuple[float, float, float, float]:
    """(cx, cy, r, rms) of the Kåsa fit refined by Gauss–Newton; rms inf if degenerate (collinear)."""
    n = pts.shape[0]
    mx, my = mean_point(pts, 0, n - 1)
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
