"""A plain description of what to draw, and the geometry viz needs to draw it.

Viz does not read scenario files itself: whoever owns the scenario builds a :class:`SceneDrawing`
and hands it in together with a :class:`~omniform.simulation.trajectory.Trajectory`.
Obstacle ``j`` at time sample ``k`` is its drawing geometry translated by
``traj.obstacle_offsets[k, j]``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

OBSTACLE_KINDS = ("circle", "polygon", "segment")


@dataclass(frozen=True)
class ObstacleDrawing:
    """One obstacle as drawn.

    Attributes:
        kind: ``'circle'``, ``'polygon'`` or ``'segment'``.
        points: circle: (1, 2) centre; polygon: (V, 2) vertices; segment: (2, 2) end points.
        radius: circle radius in m (unused for the other kinds).
        moving: whether the obstacle moves during the episode.
    """

    kind: str
    points: np.ndarray
    radius: float = 0.0
    moving: bool = False

    def __post_init__(self) -> None:
        if self.kind not in OBSTACLE_KINDS:
            raise ValueError(f"unknown obstacle kind {self.kind!r}; expected one of {OBSTACLE_KINDS}")
        pts = np.asarray(self.points, dtype=float).reshape(-1, 2)
        expected = {"circle": (1, 1), "segment": (2, 2), "polygon": (3, None)}[self.kind]
        if len(pts) < expected[0] or (expected[1] is not None and len(pts) > expected[1]):
            raise ValueError(f"{self.kind} obstacle has {len(pts)} points")
        object.__setattr__(self, "points", pts)

    def translated(self, offset: np.ndarray) -> ObstacleDrawing:
        """The same obstacle moved by ``offset`` (2,)."""
        return replace(self, points=self.points + np.asarray(offset, dtype=float).reshape(1, 2))

    @property
    def anchor(self) -> np.ndarray:
        """(2,) a representative point: the circle centre or the mean of the vertices."""
        return np.asarray(self.points.mean(axis=0))


@dataclass(frozen=True)
class SceneDrawing:
    """Everything static a figure or animation draws besides the trajectory.

    Attributes:
        obstacles: obstacles in scenario order (the order of ``traj.obstacle_offsets``).
        safe_distance: R_safe in m, drawn as a dashed outline at that distance around each obstacle.
        goal: (2,) final centroid goal.
        waypoints: (W, 2) centroid waypoints, or None.
        goal_tolerance: radius in m of the goal circle.
        robot_radius: body radius in m; 0 means point robots.
        edges: (E, 2) formation graph edges, robots indexed from 0.
        desired: (N, 2) desired positions p*_i.
        title: figure title.
    """

    obstacles: tuple[ObstacleDrawing, ...]
    safe_distance: float
    goal: np.ndarray
    waypoints: np.ndarray | None
    goal_tolerance: float
    robot_radius: float
    edges: np.ndarray
    desired: np.ndarray
    title: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "goal", np.asarray(self.goal, dtype=float).reshape(2))
        if self.waypoints is not None:
            object.__setattr__(self, "waypoints", np.asarray(self.waypoints, dtype=float).reshape(-1, 2))
        object.__setattr__(self, "edges", np.asarray(self.edges, dtype=int).reshape(-1, 2))
        object.__setattr__(self, "desired", np.asarray(self.desired, dtype=float).reshape(-1, 2))


def _wrap(angle: float) -> float:
    """Angle wrapped to (-π, π]."""
    wrapped = float(np.arctan2(np.sin(angle), np.cos(angle)))
    return np.pi if np.isclose(wrapped, -np.pi) else wrapped


def point_to_segments_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) distance from each of ``points`` (M, 2) to the nearest of the segments ``a[s]``–``b[s]``."""
    pts = np.asarray(points, dtype=float).reshape(-1, 1, 2)
    a = np.asarray(a, dtype=float).reshape(1, -1, 2)
    b = np.asarray(b, dtype=float).reshape(1, -1, 2)
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    s = np.clip(np.sum((pts - a) * ab, axis=-1) / denom, 0.0, 1.0)
    closest = a + s[..., None] * ab
    return np.asarray(np.linalg.norm(pts - closest, axis=-1).min(axis=1))


def _chain_outline(vertices: np.ndarray, distance: float, step: float, arc_step: float) -> np.ndarray:
    """Outline at ``distance`` outside a closed counter-clockwise chain (a segment is the chain a, b)."""
    n = len(vertices)
    starts = vertices
    ends = np.roll(vertices, -1, axis=0)
    direction = ends - starts
    length = np.linalg.norm(direction, axis=1)
    keep = length > 1e-12
    starts, ends, direction, length = starts[keep], ends[keep], direction[keep], length[keep]
    n = len(starts)
    normals = np.stack([direction[:, 1], -direction[:, 0]], axis=1) / length[:, None]
    pieces: list[np.ndarray] = []
    for i in range(n):
        count = max(2, int(np.ceil(length[i] / step)) + 1)
        s = np.linspace(0.0, 1.0, count)[:, None]
        pieces.append(starts[i] + s * direction[i] + distance * normals[i])
        # arc around the shared vertex towards the next edge's offset (convex corners only)
        nxt = (i + 1) % n
        a0 = float(np.arctan2(normals[i, 1], normals[i, 0]))
        turn = _wrap(float(np.arctan2(normals[nxt, 1], normals[nxt, 0])) - a0)
        if turn > 1e-9:
            count = max(2, int(np.ceil(turn / arc_step)) + 1)
            angles = a0 + np.linspace(0.0, turn, count)[1:-1]
            pieces.append(ends[i] + distance * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    outline = np.concatenate(pieces, axis=0)
    # at reflex corners the offset edges cross; drop the parts that come too close to another edge
    dist = point_to_segments_distance(outline, starts, ends)
    outline = outline[dist >= distance * (1.0 - 1e-9) - 1e-12]
    return np.vstack([outline, outline[:1]])


def safe_outline(obstacle: ObstacleDrawing, distance: float, resolution: int = 96) -> np.ndarray:
    """Closed (M, 2) outline of the points at ``distance`` from ``obstacle`` (its Minkowski outline).

    Circles give a circle of radius ``radius + distance``; polygons and segments give their edges
    offset outwards joined by arcs around the convex corners. The last point repeats the first.
    ``resolution`` is the number of points on a full circle of arcs.

    For a polygon this is the outer boundary; holes that a deep concavity may leave are not drawn.
    """
    arc_step = 2.0 * np.pi / max(8, resolution)
    if obstacle.kind == "circle":
        angles = np.linspace(0.0, 2.0 * np.pi, max(8, resolution) + 1)
        r = obstacle.radius + distance
        return np.asarray(obstacle.points[0] + r * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    vertices = obstacle.points
    if obstacle.kind == "polygon":
        x, y = vertices[:, 0], vertices[:, 1]
        signed_area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        if signed_area < 0:
            vertices = vertices[::-1]
    if distance <= 0:
        return np.vstack([vertices, vertices[:1]])
    return _chain_outline(vertices, float(distance), step=max(distance / 4.0, 1e-3), arc_step=arc_step)


def scene_bounds(scene: SceneDrawing, positions: np.ndarray, obstacle_offsets: np.ndarray,
                 margin: float = 0.08) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) enclosing the robots, goal, waypoints and obstacles at all times."""
    pts = [np.asarray(positions, dtype=float).reshape(-1, 2), scene.goal.reshape(1, 2)]
    if scene.waypoints is not None:
        pts.append(scene.waypoints)
    offsets = np.asarray(obstacle_offsets, dtype=float)
    for j, obs in enumerate(scene.obstacles):
        outline = safe_outline(obs, scene.safe_distance, resolution=16)
        if offsets.size and j < offsets.shape[1]:
            off = offsets[:, j, :]
            lo, hi = off.min(axis=0), off.max(axis=0)
            pts.extend([outline + lo, outline + hi])
        else:
            pts.append(outline)
    allp = np.concatenate(pts, axis=0)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
    pad = margin * span + scene.goal_tolerance
    return float(lo[0] - pad), float(hi[0] + pad), float(lo[1] - pad), float(hi[1] + pad)
