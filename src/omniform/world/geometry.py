"""Closest-boundary-point queries for circles, convex polygons and wall segments (eq. 3.8).

Two layers share one set of formulas:

* scalar ``@njit`` kernels (``closest_on_circle``, ``closest_on_segment``, ...) that the fused batch
  simulator calls per robot and per obstacle without allocating;
* vectorized numpy front ends (``closest_points``, ``signed_distances``) over any batch of query
  points, for perception, planning, plotting and tests.

Sign convention: a signed distance is negative inside a circle or polygon; a segment has no inside.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

KIND_CIRCLE = 0
KIND_POLYGON = 1
KIND_SEGMENT = 2


@njit(cache=True, inline="always", error_model="numpy")
def closest_on_segment(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float]:
    """Closest point to (px, py) on the segment a-b."""
    dx = bx - ax
    dy = by - ay
    den = dx * dx + dy * dy
    t = 0.0
    if den > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / den
        t = min(1.0, max(0.0, t))
    return ax + t * dx, ay + t * dy


@njit(cache=True, inline="always", error_model="numpy")
def closest_on_circle(px: float, py: float, cx: float, cy: float, r: float) -> tuple[float, float, float]:
    """Closest boundary point of the circle (c, r) to p and the signed distance.

    p* = c + r (p − c)/‖p − c‖ (SPEC §2); at the centre itself any boundary point is closest and
    the +x one is returned.
    """
    vx = px - cx
    vy = py - cy
    n = math.sqrt(vx * vx + vy * vy)
    if n < 1e-12:
        return cx + r, cy, -r
    return cx + r * vx / n, cy + r * vy / n, n - r


@njit(cache=True, inline="always", error_model="numpy")
def closest_on_chain(
    px: float, py: float, segs: np.ndarray, start: int, stop: int, ox: float, oy: float
) -> tuple[float, float, float]:
    """Closest point on segments ``segs[start:stop]`` (rows x0, y0, x1, y1) shifted by (ox, oy).

    Returns the point and its (unsigned) distance.
    """
    best = np.inf
    bx = 0.0
    by = 0.0
    for s in range(start, stop):
        qx, qy = closest_on_segment(
            px, py, segs[s, 0] + ox, segs[s, 1] + oy, segs[s, 2] + ox, segs[s, 3] + oy
        )
        d = math.sqrt((px - qx) ** 2 + (py - qy) ** 2)
        if d < best:
            best = d
            bx = qx
            by = qy
    return bx, by, best


@njit(cache=True, inline="always", error_model="numpy")
def inside_convex(
    px: float, py: float, segs: np.ndarray, start: int, stop: int, ox: float, oy: float
) -> bool:
    """Whether p is strictly inside the convex polygon whose edges are ``segs[start:stop]`` in order."""
    sign = 0.0
    for s in range(start, stop):
        ax = segs[s, 0] + ox
        ay = segs[s, 1] + oy
        cross = (segs[s, 2] - segs[s, 0]) * (py - ay) - (segs[s, 3] - segs[s, 1]) * (px - ax)
        if cross == 0.0:
            return False
        if sign == 0.0:
            sign = cross
        elif cross * sign < 0.0:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def closest_on_obstacle(
    px: float,
    py: float,
    kind: int,
    circle: np.ndarray,
    segs: np.ndarray,
    start: int,
    stop: int,
    ox: float,
    oy: float,
) -> tuple[float, float, float]:
    """Closest boundary point of one obstacle to p and the signed distance.

    Args:
        kind: ``KIND_CIRCLE``, ``KIND_POLYGON`` or ``KIND_SEGMENT``.
        circle: (3,) centre x, centre y, radius (used for circles).
        segs: (S, 4) all edge segments of the world; this obstacle owns ``segs[start:stop]``.
        ox, oy: the obstacle's current displacement (moving obstacles).
    """
    if kind == KIND_CIRCLE:
        return closest_on_circle(px, py, circle[0] + ox, circle[1] + oy, circle[2])
    qx, qy, d = closest_on_chain(px, py, segs, start, stop, ox, oy)
    if kind == KIND_POLYGON and inside_convex(px, py, segs, start, stop, ox, oy):
        d = -d
    return qx, qy, d


@njit(cache=True, inline="always", error_model="numpy")
def segments_cross(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> bool:
    """Whether the segments a-b and c-d properly intersect (used to catch a point robot jumping a wall)."""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    return d1 * d2 < 0.0 and d3 * d4 < 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _point_segment_distance(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    qx, qy = closest_on_segment(px, py, ax, ay, bx, by)
    return math.sqrt((px - qx) ** 2 + (py - qy) ** 2)


@njit(cache=True, inline="always", error_model="numpy")
def segment_obstacle_distance(
    ax: float,
    ay: float,
    bx: float,
    by: float,
    kind: int,
    circle: np.ndarray,
    segs: np.ndarray,
    start: int,
    stop: int,
    ox: float,
    oy: float,
) -> float:
    """Least distance (m) between the segment a-b and one obstacle's boundary, 0 where the segment
    crosses it (arguments as :func:`closest_on_obstacle`).

    A circle: the centre's distance from the segment less the radius (0 if that is negative). A
    polygon or a wall: the least distance to its edges (segment to segment). The scorer asks it of
    two robots outside every obstacle, so a segment inside a polygon is not treated.
    """
    if kind == KIND_CIRCLE:
        cx = circle[0] + ox
        cy = circle[1] + oy
        return max(0.0, _point_segment_distance(cx, cy, ax, ay, bx, by) - circle[2])
    best = np.inf
    for s in range(start, stop):
        cx = segs[s, 0] + ox
        cy = segs[s, 1] + oy
        dx = segs[s, 2] + ox
        dy = segs[s, 3] + oy
        if segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
            return 0.0
        best = min(
            best,
            _point_segment_distance(ax, ay, cx, cy, dx, dy),
            _point_segment_distance(bx, by, cx, cy, dx, dy),
            _point_segment_distance(cx, cy, ax, ay, bx, by),
            _point_segment_distance(dx, dy, ax, ay, bx, by),
        )
    return best


@njit(cache=True, inline="always", error_model="numpy")
def closest_on_obstacles(
    p: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    cp: np.ndarray,
) -> None:
    """Closest boundary point of every obstacle to every point p (Q, 2) into ``cp`` (Q, K, 3): x, y
    and the signed distance; ``off`` (K, 2) the obstacles' displacements (arguments as
    :func:`closest_on_obstacle`)."""
    for i in range(p.shape[0]):
        for k in range(kinds.shape[0]):
            qx, qy, d = closest_on_obstacle(
                p[i, 0],
                p[i, 1],
                kinds[k],
                circles[k],
                segs,
                seg_range[k, 0],
                seg_range[k, 1],
                off[k, 0],
                off[k, 1],
            )
            cp[i, k, 0] = qx
            cp[i, k, 1] = qy
            cp[i, k, 2] = d


def closest_points(
    world: object, points: np.ndarray, offsets: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Closest boundary point of every obstacle to every query point.

    Args:
        world: a :class:`omniform.world.world.World`.
        points: (..., 2) query points in m.
        offsets: (K, 2) obstacle displacements (moving obstacles); zero when omitted.

    Returns:
        ``(closest, signed_distance)`` shaped (..., K, 2) and (..., K).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.shape[-1] != 2:
        raise ValueError(f"points must have a last axis of length 2, got shape {pts.shape}")
    lead = pts.shape[:-1]
    flat = np.ascontiguousarray(pts.reshape(-1, 2))
    k = world.n_obstacles  # type: ignore[attr-defined]
    off = np.zeros((k, 2)) if offsets is None else np.ascontiguousarray(offsets, dtype=np.float64)
    cp = np.empty((flat.shape[0], k, 3))
    if k:
        closest_on_obstacles(
            flat,
            world.kinds,  # type: ignore[attr-defined]
            world.circles,  # type: ignore[attr-defined]
            world.segments,  # type: ignore[attr-defined]
            world.seg_range,  # type: ignore[attr-defined]
            off,
            cp,
        )
    closest = np.ascontiguousarray(cp[..., :2]).reshape(*lead, k, 2)
    return closest, np.ascontiguousarray(cp[..., 2]).reshape(*lead, k)


def signed_distances(world: object, points: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
    """(..., K) signed distance from each query point to each obstacle boundary."""
    return closest_points(world, points, offsets)[1]
