"""The scan figure, drawn headless from the perception's own results."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from omniform.perception import LidarConfig, ScanPerception
from omniform.perception.plot import plot_scan
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

SQUARE = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])


def test_scan_figure_is_written_headless(tmp_path: Path) -> None:
    cfg = LidarConfig()
    world = World.from_obstacles([
        {"circle": {"center": [-1.5, 2.5], "radius": 0.4}},
        {"segment": {"from": [-4.0, -2.0], "to": [5.0, -2.0]}},
    ])
    r = scan_world(world, SQUARE[None], cfg=cfg, rng=np.random.default_rng(1))[0, 0]
    robot = ScanPerception([1, 2, 3], SQUARE[1:], cfg)
    res = robot.update(r)
    out = plot_scan(r, res, tmp_path / "scan.png", cfg, ids=robot.ids, title="robot 0")
    assert out.exists() and out.stat().st_size > 10_000
    out2 = plot_scan(np.full(360, np.inf), None, tmp_path / "sub" / "empty.svg")
    assert out2.exists() and out2.stat().st_size > 1_000
