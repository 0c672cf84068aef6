"""The ROS 2 agent's scan between scans (deploy.ros2.scan_view.ScanView.moved): the simulators'
rule, every obstacle closest point moved as its supporting half-plane
(perception.obstacles.moved_away). Geometry by hand: a wall 0.3 m beside the robot."""

from __future__ import annotations

import numpy as np

from omniform.deploy.ros2.scan_view import ScanView
from omniform.perception import LidarConfig
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

CFG = LidarConfig().noiseless()


def _view(compensate: bool) -> ScanView:
    world = World.from_obstacles([{"segment": {"from": [-1.0, 0.3], "to": [1.0, 0.3]}}])
    view = ScanView([], np.zeros((0, 2)), CFG, broadcast=False, compensate=compensate)
    ranges = scan_world(world, np.zeros((1, 1, 2)), cfg=CFG)[0, 0]
    view.take(ranges, (0.0, 0.0, 0.0), np.zeros((0, 2)), np.array([50.0, 0.0]), 0.1)
    return view


def test_a_wall_stays_at_its_gap_while_the_robot_slides_along_it() -> None:
    view = _view(compensate=True)
    assert view.away.shape == (1, 2) and not view.away_static[0]
    np.testing.assert_allclose(view.away[0], [0.0, -0.3], atol=0.01)
    # 0.1 m along the wall and 0.05 m toward it: the gap is 0.25 m, straight across (the point of
    # the last scan would be 0.27 m away, behind the robot)
    _, away = view.moved(0.1, 0.05, np.zeros((0, 2)))
    np.testing.assert_allclose(away[0], [0.0, view.away[0, 1] + 0.05], atol=1e-12)


def test_without_compensation_the_scan_is_kept_as_it_was() -> None:
    view = _view(compensate=False)
    _, away = view.moved(0.1, 0.05, np.zeros((0, 2)))
    np.testing.assert_array_equal(away, view.away)
