"""The edge flag of the obstacles' closest points (perception.obstacles.closest_obstacles): a
cluster whose nearest return is its first or last one is seen only up to an edge, so its closest
point is no closest point of the obstacle. Geometry by hand, noiseless scans."""

from __future__ import annotations

import numpy as np

from omniform.perception import LidarConfig, ScanPerception
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

CFG = LidarConfig().noiseless()


def _closest(world: World, pos: tuple[float, float] = (0.0, 0.0)):
    r = scan_world(world, np.array([[pos]], dtype=float), cfg=CFG)[0, 0]
    return ScanPerception([], np.zeros((0, 2)), CFG).update(r)


def test_a_wall_seen_across_its_foot_is_no_edge() -> None:
    # a wall y = 1 from x = −3 to 3: the nearest return is the beam straight up, inside the cluster
    res = _closest(World.from_obstacles([{"segment": {"from": [-3.0, 1.0], "to": [3.0, 1.0]}}]))
    assert res.closest.shape == (1, 2) and res.edge is not None
    np.testing.assert_allclose(res.closest[0], [0.0, 1.0], atol=0.02)
    assert not res.edge[0]


def test_a_wall_that_starts_beside_the_robot_is_seen_up_to_its_end() -> None:
    # y = 1 from x = 0.6 to 4 (bearings 14°..59°): the nearest point is the wall's end (0.6, 1), the
    # last return of its cluster in scan order: an edge; a disc below is a closest point (interior)
    world = World.from_obstacles([
        {"segment": {"from": [0.6, 1.0], "to": [4.0, 1.0]}},
        {"circle": {"center": [0.0, -2.0], "radius": 0.4}},
    ])
    res = _closest(world)
    assert res.edge is not None and res.closest.shape == (2, 2)
    by_y = {round(float(q[1])): bool(e) for q, e in zip(res.closest, res.edge, strict=True)}
    assert by_y == {1: True, -2: False}
    wall = res.closest[np.argmax(res.closest[:, 1])]
    np.testing.assert_allclose(wall, [0.6, 1.0], atol=0.03)


def test_the_batch_perception_marks_the_same_rows() -> None:
    from omniform.perception import FastPerception

    world = World.from_obstacles([
        {"segment": {"from": [0.6, 1.0], "to": [4.0, 1.0]}},
        {"circle": {"center": [0.0, -2.0], "radius": 0.4}},
    ])
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=CFG)
    fp = FastPerception(1, [[]], np.zeros((1, 2)), CFG)
    _, _, away, count = fp.update(r)
    assert count[0, 0] == 2
    single = _closest(world)
    np.testing.assert_allclose(-away[0, 0, :2], single.closest, atol=1e-12)
    assert list(fp.away_edge[0, 0, :2]) == list(single.edge)
