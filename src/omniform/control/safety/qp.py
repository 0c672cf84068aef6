"""The filter's QP, solved exactly: min ‖u − u_nom‖² over a convex polygon of half-planes in 2-D.

The feasible set of a 2-D QP with linear constraints is a convex polygon. It is built exactly by
clipping a start polygon (the acceleration K-gon around the current velocity) by every other
half-plane in turn (Sutherland–Hodgman; one half-plane turns an m-gon into at most an (m+1)-gon).
If u_nom is outside it, the minimiser is the nearest point of its boundary: the projection onto
one edge (one active constraint) or a vertex (two active constraints), found by checking every
edge. That is the active-set enumeration of the 2-D QP restricted to the pairs that are actually
adjacent on the feasible polygon: O(C·m) for C constraints instead of O(C³). An empty polygon is
the infeasible verdict. Nothing is allocated: the polygon lives in a caller's (2, P, 2) buffer.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import AX, AY, BETA, USED
from omniform.core.jit import njit_borrowed
from omniform.world.geometry import closest_on_segment

#: A vertex counts as on a half-plane's boundary within this distance (m/s): clipping then keeps
#: it instead of creating a sliver vertex next to it.
EPS = 1e-12


@njit(cache=True, inline="always", error_model="numpy")
def regular_polygon(poly: np.ndarray, cx: float, cy: float, radius: float, prm: np.ndarray) -> int:
    """The K-gon of circumradius ``radius`` around (cx, cy), vertices counter-clockwise into
    ``poly`` (≥ K, 2), edge k with outward normal (cos φ_k, sin φ_k); returns K."""
    k = int(prm[S.SIDES])
    o = S.NORMALS + 2 * k
    for j in range(k):
        # vertex j joins edges j and j + 1: direction φ_j + π/K
        poly[j, 0] = cx + radius * prm[o + 2 * j]
        poly[j, 1] = cy + radius * prm[o + 2 * j + 1]
    return k


@njit(cache=True, inline="always", error_model="numpy")
def clip(src: np.ndarray, m: int, ax: float, ay: float, b: float, dst: np.ndarray) -> int:
    """The convex polygon src[:m] ∩ {x: a·x ≤ b} into dst; returns its vertex count (0: empty).

    Vertices within ``EPS`` of the line count as inside; an edge that crosses from strictly inside
    to strictly outside (or back) contributes its crossing point.
    """
    cap = dst.shape[0]
    out = 0
    for k in range(m):
        j = k + 1 if k + 1 < m else 0
        px = src[k, 0]
        py = src[k, 1]
        fp = ax * px + ay * py - b
        fq = ax * src[j, 0] + ay * src[j, 1] - b
        if fp <= EPS and out < cap:
            dst[out, 0] = px
            dst[out, 1] = py
            out += 1
        if ((fp < -EPS and fq > EPS) or (fp > EPS and fq < -EPS)) and out < cap:
            t = fp / (fp - fq)
            dst[out, 0] = px + t * (src[j, 0] - px)
            dst[out, 1] = py + t * (src[j, 1] - py)
            out += 1
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _closer(
    x: float, y: float, px: float, py: float, qx: float, qy: float, best: float, bx: float, by: float
) -> tuple[float, float, float]:
    """(best, bx, by): the squared distance from (x, y) and the nearest point found so far,
    replaced by the segment (px, py)–(qx, qy)'s nearest point where that is strictly nearer."""
    sx, sy = closest_on_segment(x, y, px, py, qx, qy)
    d = (x - sx) ** 2 + (y - sy) ** 2
    if d < best:
        return d, sx, sy
    return best, bx, by


@njit(cache=True, inline="always", error_model="numpy")
def nearest_on_boundary(x: float, y: float, poly: np.ndarray, m: int) -> tuple[float, float]:
    """The point of the boundary of the convex polygon poly[:m] (m ≥ 1) nearest to (x, y)."""
    bx = poly[0, 0]
    by = poly[0, 1]
    best = (x - bx) ** 2 + (y - by) ** 2
    for k in range(m):
        j = k + 1 if k + 1 < m else 0
        best, bx, by = _closer(x, y, poly[k, 0], poly[k, 1], poly[j, 0], poly[j, 1], best, bx, by)
    return bx, by


@njit(cache=True, inline="always", error_model="numpy")
def satisfies(rows: np.ndarray, n: int, x: float, y: float, tol: float) -> bool:
    """Whether (x, y) keeps every row a·x ≤ β of rows[:n] within tol."""
    for k in range(n):  # noqa: SIM110 (a loop compiles; a generator in all() does not)
        if rows[k, AX] * x + rows[k, AY] * y > rows[k, BETA] + tol:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def inside(poly: np.ndarray, m: int, x: float, y: float) -> bool:
    """Whether (x, y) is inside the counter-clockwise convex polygon poly[:m] (m ≥ 3)."""
    if m < 3:
        return False
    for k in range(m):
        j = k + 1 if k + 1 < m else 0
        cross = (poly[j, 0] - poly[k, 0]) * (y - poly[k, 1]) - (poly[j, 1] - poly[k, 1]) * (x - poly[k, 0])
        if cross < 0.0:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _box(poly: np.ndarray, m: int) -> tuple[float, float, float, float, float]:
    """The bounding box of poly[:m] (x_lo, x_hi, y_lo, y_hi) and 1 + its largest coordinate's size."""
    x_lo = poly[0, 0]
    x_hi = x_lo
    y_lo = poly[0, 1]
    y_hi = y_lo
    for k in range(1, m):
        x_lo = min(x_lo, poly[k, 0])
        x_hi = max(x_hi, poly[k, 0])
        y_lo = min(y_lo, poly[k, 1])
        y_hi = max(y_hi, poly[k, 1])
    return x_lo, x_hi, y_lo, y_hi, 1.0 + max(max(abs(x_lo), abs(x_hi)), max(abs(y_lo), abs(y_hi)))


# The regular K-gon of regular_polygon in O(1), without building it: the same answers bit for bit.
# Only the ≤ 3 edges facing a point's direction from the centre can decide: another edge's normal
# lies at least 3π/K from the point's direction, so where the point is within R·cos(π/K)/cos(3π/K)
# of the centre that edge keeps it by a margin far above rounding, and where it is farther the
# facing edge breaks by such a margin. The few edges are computed with regular_polygon's and the
# loops' own arithmetic.


@njit(cache=True, inline="always", error_model="numpy")
def _vertex(cx: float, cy: float, radius: float, prm: np.ndarray, j: int) -> tuple[float, float]:
    """Vertex j (mod K) of :func:`regular_polygon`'s K-gon, computed as it does."""
    k = int(prm[S.SIDES])
    o = S.NORMALS + 2 * k + 2 * (j % k)
    return cx + radius * prm[o], cy + radius * prm[o + 1]


@njit(cache=True, inline="always", error_model="numpy")
def facing(dx: float, dy: float, prm: np.ndarray) -> int:
    """The K-gon's edge normal k (angle 2πk/K, ``params.NORMALS``) nearest the direction (dx, dy)
    (or, where two are about as near, either)."""
    k = int(prm[S.SIDES])
    return math.floor(math.atan2(dy, dx) * k / (2.0 * math.pi) + 0.5) % k


@njit(cache=True, inline="always", error_model="numpy")
def inside_regular(cx: float, cy: float, radius: float, prm: np.ndarray, x: float, y: float) -> bool:
    """``inside(poly, K, x, y)`` for ``poly`` = :func:`regular_polygon` (cx, cy, radius), in O(1)."""
    dx = x - cx
    dy = y - cy
    if dx * dx + dy * dy < (radius * prm[S.INNER] * (1.0 - 1e-6)) ** 2:
        return True  # inside the inscribed circle by far more than rounding
    e = facing(dx, dy, prm) - 1  # the loop's edge e joins vertices e, e + 1: its normal is e + 1
    for k in range(e - 1, e + 2):
        qx, qy = _vertex(cx, cy, radius, prm, k)
        rx, ry = _vertex(cx, cy, radius, prm, k + 1)
        if (rx - qx) * (y - qy) - (ry - qy) * (x - qx) < 0.0:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def keeps_regular(
    cx: float, cy: float, beta0: float, prm: np.ndarray, x: float, y: float, tol: float
) -> bool:
    """Whether (x, y) keeps every row n_k·u ≤ β0 + n_k·c of a K-gon's half-planes within tol
    (``filter.limit_rows``' rows: c = (cx, cy) and β0 its inradius), as :func:`satisfies` over
    them, in O(1)."""
    dx = x - cx
    dy = y - cy
    if dx * dx + dy * dy < (beta0 * (1.0 - 1e-6)) ** 2:
        return True
    k = int(prm[S.SIDES])
    j = facing(dx, dy, prm)
    for a in range(j - 1, j + 2):
        o = S.NORMALS + 2 * (a % k)
        nx = prm[o]
        ny = prm[o + 1]
        if nx * x + ny * y > beta0 + nx * cx + ny * cy + tol:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def nearest_on_regular(
    cx: float, cy: float, radius: float, prm: np.ndarray, x: float, y: float
) -> tuple[float, float]:
    """``nearest_on_boundary(x, y, poly, K)`` for a point outside ``poly`` = :func:`regular_polygon`
    (cx, cy, radius), in O(1): the loop's candidates in its order (vertex 0, then the edges in
    ascending order) over the edge facing the point and its two neighbours."""
    k = int(prm[S.SIDES])
    e = (facing(x - cx, y - cy, prm) - 1) % k
    a0, a1, a2 = e - 1, e, e + 1
    if e == 0:
        a0, a1, a2 = 0, 1, k - 1
    elif e == k - 1:
        a0, a1, a2 = 0, k - 2, k - 1
    bx, by = _vertex(cx, cy, radius, prm, 0)
    best = (x - bx) ** 2 + (y - by) ** 2
    for edge in (a0, a1, a2):
        px, py = _vertex(cx, cy, radius, prm, edge)
        qx, qy = _vertex(cx, cy, radius, prm, edge + 1)
        best, bx, by = _closer(x, y, px, py, qx, qy, best, bx, by)
    return bx, by


@njit_borrowed()
def solve(
    ux: float, uy: float, rows: np.ndarray, n: int, poly: np.ndarray, m: int
) -> tuple[float, float, bool]:
    """argmin ‖x − u‖² over poly[0, :m] ∩ {rows[k] with USED: a·x ≤ β}.

    Args:
        ux, uy: the point to project (u_nom, m/s).
        rows: (≥ n, ROW_SIZE) half-planes (``control.safety.barrier`` columns AX, AY, BETA, USED).
        n: rows in use.
        poly: (2, P, 2) polygon buffers; poly[0, :m] holds the start polygon (convex, counter-
            clockwise) and P must be at least m plus the number of rows used.
        m: the start polygon's vertex count.

    Returns:
        (x, y, feasible): the minimiser, or (0, 0, False) when the set is empty.
    """
    # every vertex of every clipped polygon lies in the start polygon's bounding box (up to
    # rounding): a row the whole box keeps by more than the rounding cannot cut, and its clip would
    # copy the polygon unchanged, so it is skipped (the same answer, bit for bit)
    x_lo, x_hi, y_lo, y_hi, scale = _box(poly[0], m)
    cur = 0
    for k in range(n):
        if rows[k, USED] < 0.5:
            continue
        ax = rows[k, AX]
        ay = rows[k, AY]
        b = rows[k, BETA]
        reach = ax * (x_hi if ax > 0.0 else x_lo) + ay * (y_hi if ay > 0.0 else y_lo)
        if reach - b < -(EPS + 1e-9 * (abs(ax) + abs(ay) + abs(b)) * scale):
            continue
        m = clip(poly[cur], m, ax, ay, b, poly[1 - cur])
        cur = 1 - cur
        if m == 0:
            return 0.0, 0.0, False
    if inside(poly[cur], m, ux, uy):
        return ux, uy, True
    x, y = nearest_on_boundary(ux, uy, poly[cur], m)
    return x, y, True
