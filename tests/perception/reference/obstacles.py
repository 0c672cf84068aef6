"""Reference obstacle detection from one robot's scan clusters, in the robot's own frame (numpy; the
readable counterpart of :mod:`omniform.perception.obstacles`).

Every cluster that is not a tracked robot is an obstacle. Its shape is fitted as

* a **circle** (algebraic least squares, Kåsa, refined by geometric Gauss–Newton) when that fits
  clearly better than a straight line, the radius is plausible and the circle bulges toward the
  robot (its centre is beyond the returns);
* otherwise a **polyline**: the points are split recursively at the point farthest from the chord
  (iterative end-point fit) while it deviates more than a range-scaled tolerance, and every piece
  is replaced by its total-least-squares segment (PCA) spanning the piece's returns. A straight
  wall stays one segment; a polygon corner gives two.
* one or two returns give a **point**.

The obstacle's closest point to the robot is the closest point of the fitted shape to the origin
(never farther or nearer than the closest return by more than the fit's tolerance, else that
return), and
``away = robot − closest = −closest`` is what :func:`omniform.control.reactive.avoidance_input`
takes. A polyline with several local minima of the distance (feet of the perpendicular inside
their segments, vertices both segments clamp to), with the outline between two rising more than
the largest split tolerance above the farther one, gives each (:func:`fit_obstacle_points`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from tests.perception.reference.clustering import Cluster

from omniform.perception.params import ObstacleParams

__all__ = [
    "FittedShape",
    "ObstacleSet",
    "detect_obstacles",
    "fit_circle",
    "fit_line",
    "fit_polyline",
]


@dataclass(frozen=True)
class FittedShape:
    """The fitted outline of one obstacle cluster (robot frame, m).

    Attributes:
        kind: ``"circle"``, ``"polyline"`` or ``"point"``.
        center, radius: the circle (``kind == "circle"``).
        segments: (S, 4) x0, y0, x1, y1 of the polyline pieces (``kind == "polyline"``).
        rms: RMS residual of the returns to the shape.
    """

    kind: str
    center: np.ndarray = field(default_factory=lambda: np.zeros(2))
    radius: float = 0.0
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    rms: float = 0.0


@dataclass(frozen=True)
class ObstacleSet:
    """Detected obstacles of one scan, nearest first.

    Attributes:
        away: (M, 2) robot − closest point (robot frame), the input of ``avoidance_input``.
        closest: (M, 2) closest points in the robot frame.
        distance: (M,) their distances in m.
        shapes: the M fitted shapes.
        cluster: (M,) index of each obstacle's cluster in the scan's cluster list.
    """

    away: np.ndarray
    closest: np.ndarray
    distance: np.ndarray
    shapes: tuple[FittedShape, ...]
    cluster: np.ndarray

    @property
    def count(self) -> int:
        return int(self.away.shape[0])


def fit_circle(points: np.ndarray, iterations: int = 10) -> tuple[np.ndarray, float, float]:
    """Circle through ``points`` (n ≥ 3): algebraic (Kåsa) fit refined by Gauss–Newton.

    Returns ``(centre, radius, rms)``; ``rms`` is inf for a degenerate (collinear) set.
    """
    pts = np.asarray(points, dtype=np.float64)
    m = pts.mean(axis=0)
    q = pts - m  # centred for conditioning
    A = np.column_stack([q, np.ones(len(q))])
    b = (q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:2] / 2.0
    r2 = sol[2] + c @ c
    if not np.isfinite(r2) or r2 <= 0.0:
        return m, 0.0, np.inf
    r = float(np.sqrt(r2))
    for _ in range(iterations):
        d = q - c
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        res = dist - r
        J = np.column_stack([-d / dist[:, None], -np.ones(len(q))])
        try:
            step = np.linalg.solve(J.T @ J + 1e-12 * np.eye(3), -J.T @ res)
        except np.linalg.LinAlgError:
            break
        c = c + step[:2]
        r = r + float(step[2])
        if float(np.abs(step).max()) < 1e-9:
            break
    dist = np.hypot(*(q - c).T)
    rms = float(np.sqrt(np.mean((dist - r) ** 2)))
    if not np.isfinite(rms) or r <= 0.0:
        return m, 0.0, np.inf
    return c + m, abs(r), rms


def fit_line(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total-least-squares segment of ``points`` (n ≥ 2): ``(segment (4,), rms)``.

    The segment lies on the principal axis and spans the projections of the points.
    """
    pts = np.asarray(points, dtype=np.float64)
    m = pts.mean(axis=0)
    q = pts - m
    _, s, vt = np.linalg.svd(q, full_matrices=False)
    u = vt[0]
    t = q @ u
    rms = float(s[-1] / np.sqrt(len(pts))) if len(s) > 1 else 0.0
    a = m + t.min() * u
    b = m + t.max() * u
    return np.array([a[0], a[1], b[0], b[1]]), rms


def _split(pts: np.ndarray, tol: np.ndarray, lo: int, hi: int, out: list[tuple[int, int]]) -> None:
    """Iterative end-point fit of pts[lo:hi+1] into index pieces (inclusive ends)."""
    stack = [(lo, hi)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            out.append((a, b))
            continue
        e = pts[b] - pts[a]
        n = float(np.hypot(*e))
        seg = pts[a + 1 : b] - pts[a]
        dev = np.abs(seg[:, 0] * e[1] - seg[:, 1] * e[0]) / n if n > 1e-12 else np.hypot(*seg.T)
        k = int(np.argmax(dev - tol[a + 1 : b]))
        if dev[k] > tol[a + 1 + k]:
            split = a + 1 + k
            stack.append((split, b))
            stack.append((a, split))
        else:
            out.append((a, b))


def fit_polyline(points: np.ndarray, tol: np.ndarray | float) -> tuple[np.ndarray, float]:
    """Split-and-fit polyline of ordered ``points``: ``(segments (S, 4), rms)``.

    Args:
        tol: split tolerance in m, scalar or per point.
    """
    segs, rms, _ = polyline_pieces(points, tol)
    return segs, rms


def polyline_pieces(
    points: np.ndarray, tol: np.ndarray | float
) -> tuple[np.ndarray, float, list[tuple[int, int]]]:
    """:func:`fit_polyline` and its pieces' first and last point indices, in scan order."""
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    t = np.broadcast_to(np.asarray(tol, dtype=np.float64), (n,))
    pieces: list[tuple[int, int]] = []
    _split(pts, t, 0, n - 1, pieces)
    pieces.sort()
    # merge neighbouring pieces whose joint line fits within half the tolerance (noise splits)
    merged = [pieces[0]]
    for a, b in pieces[1:]:
        a0, _ = merged[-1]
        _, rms = fit_line(pts[a0 : b + 1])
        if rms <= 0.5 * float(np.median(t[a0 : b + 1])):
            merged[-1] = (a0, b)
        else:
            merged.append((a, b))
    segs = []
    sq = 0.0
    for a, b in merged:
        seg, rms = fit_line(pts[a : b + 1])
        segs.append(seg)
        sq += rms**2 * (b - a + 1)
    return np.array(segs).reshape(-1, 4), float(np.sqrt(sq / n)), merged


def _closest_on_segments(segs: np.ndarray) -> np.ndarray:
    """Closest point to the origin over segments (S, 4)."""
    a = segs[:, :2]
    e = segs[:, 2:] - a
    den = (e**2).sum(axis=1)
    t = np.where(den > 0.0, np.clip(-(a * e).sum(axis=1) / np.where(den > 0.0, den, 1.0), 0.0, 1.0), 0.0)
    q = a + t[:, None] * e
    return np.asarray(q[int(np.argmin(np.hypot(q[:, 0], q[:, 1])))])


def surface_points(pts: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """(P, 2): the closest point of the polyline of ``pts`` (n, 2) to the origin, then every other
    local minimum of the distance along it, in scan order: a foot of the perpendicular strictly
    inside its segment, or a vertex both segments clamp to (not the polyline's two ends); two count
    apart only where the outline's vertices between them rise more than max(tol) above the farther."""
    segs, _, pieces = polyline_pieces(pts, tol)
    slack = float(np.max(tol))
    # the feet (as the closest point), and which end they clamp to in scan order
    a = segs[:, :2]
    e = segs[:, 2:] - a
    den = (e**2).sum(axis=1)
    raw = np.where(den > 0.0, -(a * e).sum(axis=1) / np.where(den > 0.0, den, 1.0), 0.0)
    feet = a + np.clip(raw, 0.0, 1.0)[:, None] * e
    d = np.hypot(feet[:, 0], feet[:, 1])
    first = pts[[i for i, _ in pieces]]
    flip = np.hypot(*(segs[:, 2:] - first).T) < np.hypot(*(segs[:, :2] - first).T)
    side = np.where(raw <= 0.0, -1, np.where(raw >= 1.0, 1, 0)) * np.where(flip, -1, 1)
    ordered = np.where(flip[:, None], segs[:, [2, 3, 0, 1]], segs)
    ends = np.hypot(ordered[:, [0, 2]], ordered[:, [1, 3]])  # (S, 2) start, end in scan order
    best = int(np.argmin(d))
    s = len(segs)
    vertex = np.zeros(s, dtype=bool)
    for p in range(s - 1):  # a vertex both segments clamp to: the nearer of the two feet
        if side[p] == 1 and side[p + 1] == -1:
            vertex[p if d[p] <= d[p + 1] else p + 1] = True
    kept: list[int] = []
    for p in [int(k) for k in np.flatnonzero((side == 0) | vertex | (np.arange(s) == best))]:
        if kept:
            k = kept[-1]
            between = np.concatenate([[ends[k, 1]], ends[k + 1 : p].ravel(), [ends[p, 0]]])
            if between.max() - max(d[k], d[p]) <= slack:
                if k != best and (p == best or d[p] < d[k]):
                    kept[-1] = p
                continue
        kept.append(p)
    return np.array([feet[best]] + [feet[k] for k in kept if k != best])


def fit_obstacle_points(cluster: Cluster, params: ObstacleParams | None = None) -> np.ndarray:
    """(P, 2): :func:`fit_obstacle`'s closest point, then, where the outline is a polyline and that
    point is its own, the closest points of the other surfaces facing the robot
    (:func:`surface_points`)."""
    p = ObstacleParams() if params is None else params
    shape, closest = fit_obstacle(cluster, params)
    if shape.kind != "polyline":
        return closest[None]
    tol = np.maximum(p.split_tol_min, p.split_tol_rel * cluster.ranges)
    pts = surface_points(cluster.points, tol)
    if not np.array_equal(pts[0], closest):  # the fit was not trusted: the closest return alone
        return closest[None]
    return pts


def fit_obstacle(cluster: Cluster, params: ObstacleParams | None = None) -> tuple[FittedShape, np.ndarray]:
    """Fit one obstacle cluster: ``(shape, closest point)`` in the robot frame."""
    p = ObstacleParams() if params is None else params
    pts = cluster.points
    nearest = cluster.closest_point
    if len(pts) < 3 or float(np.hypot(*nearest)) > p.fit_range:
        return FittedShape("point", center=nearest.copy()), nearest
    tol = np.maximum(p.split_tol_min, p.split_tol_rel * cluster.ranges)
    segs, poly_rms = fit_polyline(pts, tol)
    _, line_rms = fit_line(pts)
    shape = FittedShape("polyline", segments=segs, rms=poly_rms)
    closest = _closest_on_segments(segs)
    if len(pts) >= p.min_circle_points:
        c, r, c_rms = fit_circle(pts)
        plausible = 0.0 < r <= p.max_circle_radius and float(np.hypot(*c)) > float(np.hypot(*nearest))
        if plausible and c_rms < p.circle_ratio * line_rms and c_rms <= 1.5 * poly_rms + 1e-3:
            shape = FittedShape("circle", center=c, radius=r, rms=c_rms)
            n = float(np.hypot(*c))
            closest = c * (1.0 - r / n)
    # the fitted closest point must be as far as the closest return (within the fit's noise): a bad
    # fit never makes the obstacle look farther away than it was measured, nor nearer — a circle
    # fitted to a few returns of a wall seen at a grazing angle can pass through the robot itself
    slack = float(np.max(tol))
    if abs(float(np.hypot(*closest)) - float(np.hypot(*nearest))) > slack:
        closest = nearest
    return shape, np.asarray(closest)


def detect_obstacles(
    clusters: Sequence[Cluster], exclude: Iterable[int] = (), params: ObstacleParams | None = None
) -> ObstacleSet:
    """Fit every cluster not in ``exclude`` (the tracked robots' clusters) as an obstacle."""
    skip = {int(k) for k in exclude if int(k) >= 0}
    shapes: list[FittedShape] = []
    closest: list[np.ndarray] = []
    index: list[int] = []
    for k, c in enumerate(clusters):
        if k in skip:
            continue
        shape, _ = fit_obstacle(c, params)
        for q in fit_obstacle_points(c, params):
            shapes.append(shape)
            closest.append(q)
            index.append(k)
    cl = np.array(closest).reshape(-1, 2)
    dist = np.hypot(cl[:, 0], cl[:, 1])
    order = np.argsort(dist, kind="stable")
    cl = cl[order]
    return ObstacleSet(
        away=-cl,
        closest=cl,
        distance=dist[order],
        shapes=tuple(shapes[i] for i in order),
        cluster=np.asarray(index, dtype=np.int64)[order],
    )
