"""Closest boundary points: on the boundary, and no boundary point nearer (property tests)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omniform.world.geometry import closest_points
from omniform.world.world import World

coord = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def _boundary_samples(obs: dict, n: int = 2000) -> np.ndarray:
    if "circle" in obs:
        c = np.asarray(obs["circle"]["center"])
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return c + obs["circle"]["radius"] * np.c_[np.cos(th), np.sin(th)]
    t = np.linspace(0, 1, n // 4)[:, None]
    return np.vstack([a + t * (b - a) for a, b in _edges(obs)])


def _edges(obs: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    if "polygon" in obs:
        v = np.asarray(obs["polygon"], dtype=float)
        return list(zip(v, np.roll(v, -1, axis=0), strict=True))
    return [(np.asarray(obs["segment"]["from"], float), np.asarray(obs["segment"]["to"], float))]


def _on_boundary(obs: dict, q: np.ndarray) -> bool:
    """Whether q lies on the obstacle's boundary within 1 µm, by the exact distance to the circle
    or to each edge (sampling a 20 m segment would leave gaps wider than the tolerance)."""
    if "circle" in obs:
        c = np.asarray(obs["circle"]["center"])
        return abs(float(np.hypot(*(q - c))) - obs["circle"]["radius"]) < 1e-6
    dist = []
    for a, b in _edges(obs):
        t = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        dist.append(float(np.hypot(*(q - (a + t * (b - a))))))
    return min(dist) < 1e-6


obstacles = st.one_of(
    st.builds(lambda x, y, r: {"circle": {"center": [x, y], "radius": r}}, coord, coord, st.floats(0.1, 3)),
    st.builds(
        lambda x, y, w, h, a: {"polygon": _rotated_rect(x, y, w, h, a)},
        coord,
        coord,
        st.floats(0.2, 4),
        st.floats(0.2, 4),
        st.floats(0, np.pi),
    ),
    st.builds(
        lambda a, b, c, d: {"segment": {"from": [a, b], "to": [c + 0.5, d]}}, coord, coord, coord, coord
    ).filter(
        lambda o: (
            np.hypot(
                o["segment"]["from"][0] - o["segment"]["to"][0],
                o["segment"]["from"][1] - o["segment"]["to"][1],
            )
            > 0.1
        )
    ),
)


def _rotated_rect(x, y, w, h, a):
    pts = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (pts @ rot.T + [x, y]).tolist()


@settings(max_examples=150, deadline=None)
@given(obs=obstacles, px=coord, py=coord)
def test_closest_point_is_on_boundary_and_nearest(obs, px, py):
    world = World.from_obstacles([obs])
    p = np.array([px, py])
    q, d = closest_points(world, p)
    q = q[0]
    assert _on_boundary(obs, q)
    dist_q = float(np.hypot(*(p - q)))
    assert abs(d[0]) == pytest.approx(dist_q, abs=1e-9)
    samples = _boundary_samples(obs)
    assert np.min(np.hypot(*(samples - p).T)) >= dist_q - 1e-9


def test_signed_distance_negative_inside():
    world = World.from_obstacles(
        [
            {"circle": {"center": [0, 0], "radius": 1.0}},
            {"polygon": [[5, 0], [7, 0], [7, 2], [5, 2]]},
            {"segment": {"from": [0, 5], "to": [4, 5]}},
        ]
    )
    _, d = closest_points(world, np.array([[0.5, 0.0], [6.0, 1.5], [2.0, 5.0]]))
    assert d[0, 0] == pytest.approx(-0.5)
    assert d[1, 1] == pytest.approx(-0.5)
    assert d[2, 2] == pytest.approx(0.0)


def test_vectorized_shapes_and_moving_offsets():
    world = World.from_obstacles(
        [
            {"circle": {"center": [0, 0], "radius": 1.0}, "motion": {"velocity": [1.0, 0.0]}},
            {
                "circle": {"center": [0, 5], "radius": 1.0},
                "motion": {"waypoints": [[4, 5]], "speed": 2.0, "loop": True},
            },
        ]
    )
    off = world.offsets(np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(off[:, 0], [[0, 0], [1, 0], [2, 0], [3, 0]])
    # out 4 m at 2 m/s, then back: at t = 3 s it is 2 m out again
    np.testing.assert_allclose(off[:, 1], [[0, 0], [2, 0], [4, 0], [2, 0]])
    q, d = closest_points(world, np.zeros((3, 5, 2)), off[2])
    assert q.shape == (3, 5, 2, 2) and d.shape == (3, 5, 2)
    assert d[0, 0, 0] == pytest.approx(1.0)
