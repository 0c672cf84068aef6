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

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import AX, AY, BETA, USED
from omniform.core.jit import njit_borrowed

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
def nearest_on_boundary(x: float, y: float, poly: np.ndarray, m: int) -> tuple[float, float]:
    """The point of the boundary of the convex polygon poly[:m] (m ≥ 1) nearest to (x, y)."""
    bx = poly[0, 0]
    by = poly[0, 1]
    best = (x - bx) ** 2 + (y - by) ** 2
    for k in range(m):
        j = k + 1 if k + 1 < m else 0
        px = poly[k, 0]
        py = poly[k, 1]
        ex = poly[j, 0] - px
        ey = poly[j, 1] - py
        ee = ex * ex + ey * ey
        t = 0.0
        if ee > 0.0:
            t = min(1.0, max(0.0, ((x - px) * ex + (y - py) * ey) / ee))
        qx = px + t * ex
        qy = py + t * ey
        e = (x - qx) ** 2 + (y - qy) ** 2
        if e < best:
            best = e
            bx = qx
            by = qy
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
    cur = 0
    for k in range(n):
        if rows[k, USED] < 0.5:
            continue
        m = clip(poly[cur], m, rows[k, AX], rows[k, AY], rows[k, BETA], poly[1 - cur])
        cur = 1 - cur
        if m == 0:
            return 0.0, 0.0, False
    if inside(poly[cur], m, ux, uy):
        return ux, uy, True
    x, y = nearest_on_boundary(ux, uy, poly[cur], m)
    return x, y, True
