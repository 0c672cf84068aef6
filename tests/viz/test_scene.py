"""Geometry of the safe-distance outlines, checked against an independent distance computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.viz.scene import ObstacleDrawing, SceneDrawing, safe_outline, scene_bounds


def _distance_to_segment(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    bx, by = b
    px, py = p
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    s = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - (ax + s * dx), py - (ay + s * dy))


def _inside_polygon(p: tuple[float, float], vertices: np.ndarray) -> bool:
    inside = False
    n = len(vertices)
    for i in range(n):
        (x1, y1), (x2, y2) = vertices[i], vertices[(i + 1) % n]
        if (y1 > p[1]) != (y2 > p[1]) and p[0] < x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _distance_to_polygon(p: tuple[float, float], vertices: np.ndarray) -> float:
    if _inside_polygon(p, vertices):
        return 0.0
    n = len(vertices)
    return min(_distance_to_segment(p, tuple(vertices[i]), tuple(vertices[(i + 1) % n])) for i in range(n))


POLYGONS = {
    "square": np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
    "clockwise triangle": np.array([[0.0, 0.0], [0.5, 2.0], [2.0, 0.3]]),
    "L shape": np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.8], [0.8, 0.8], [0.8, 2.0], [0.0, 2.0]]),
    "comb": np.array([[0, 0], [3, 0], [3, 2], [2.2, 2], [2.2, 1], [1.8, 1], [1.8, 2], [0, 2]], dtype=float),
}


@pytest.mark.parametrize("name", sorted(POLYGONS))
@pytest.mark.parametrize("distance", [0.2, 0.5])
def test_polygon_outline_is_at_safe_distance(name: str, distance: float) -> None:
    vertices = POLYGONS[name]
    outline = safe_outline(ObstacleDrawing("polygon", vertices), distance)
    assert len(outline) > 20
    np.testing.assert_allclose(outline[0], outline[-1])
    for p in outline:
        assert abs(_distance_to_polygon((float(p[0]), float(p[1])), vertices) - distance) < 1e-6


@pytest.mark.parametrize("distance", [0.1, 0.5, 1.5])
def test_segment_outline_is_at_safe_distance(distance: float) -> None:
    a, b = (0.0, -3.0), (10.0, -2.0)
    outline = safe_outline(ObstacleDrawing("segment", np.array([a, b])), distance)
    assert len(outline) > 20
    for p in outline:
        assert abs(_distance_to_segment((float(p[0]), float(p[1])), a, b) - distance) < 1e-6
    # the outline goes all the way around: points on both sides and beyond both ends
    side = (outline[:, 0] - a[0]) * (b[1] - a[1]) - (outline[:, 1] - a[1]) * (b[0] - a[0])
    assert side.min() < 0 < side.max()
    assert outline[:, 0].min() < a[0] - 0.9 * distance and outline[:, 0].max() > b[0] + 0.9 * distance


def test_circle_outline_radius() -> None:
    outline = safe_outline(ObstacleDrawing("circle", np.array([[4.0, 7.0]]), radius=0.75), 0.5)
    np.testing.assert_allclose(np.hypot(outline[:, 0] - 4.0, outline[:, 1] - 7.0), 1.25, atol=1e-12)


def test_outline_covers_the_whole_polygon() -> None:
    """Every polygon vertex lies inside the outline's bounding box by at least the distance."""
    vertices = POLYGONS["L shape"]
    outline = safe_outline(ObstacleDrawing("polygon", vertices), 0.3)
    assert outline[:, 0].min() == pytest.approx(vertices[:, 0].min() - 0.3)
    assert outline[:, 1].max() == pytest.approx(vertices[:, 1].max() + 0.3)


def test_bad_obstacles_are_rejected() -> None:
    with pytest.raises(ValueError, match="kind"):
        ObstacleDrawing("ellipse", np.zeros((1, 2)))
    with pytest.raises(ValueError, match="points"):
        ObstacleDrawing("segment", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="points"):
        ObstacleDrawing("polygon", np.zeros((2, 2)))


def test_translated_and_bounds(scene: SceneDrawing) -> None:
    moved = scene.obstacles[0].translated(np.array([1.0, -2.0]))
    np.testing.assert_allclose(moved.points, scene.obstacles[0].points + np.array([1.0, -2.0]))
    positions = np.zeros((3, 4, 2))
    offsets = np.zeros((3, len(scene.obstacles), 2))
    offsets[:, 3] = [[0, 0], [0, -5], [0, -10]]
    xmin, xmax, ymin, _ = scene_bounds(scene, positions, offsets)
    assert xmin < -1.0 and xmax > 11.0
    assert ymin < 4.0 - 10.0 - 0.35 - 0.5  # the moving circle at its lowest
