"""The numpy reference itself (tests/perception/reference): the shapes it fits and the statistics it
counts, which the compiled product does not return but the comparisons rely on."""

from __future__ import annotations

import numpy as np
import pytest
from tests.perception.reference import fit_known_circle, perceive, validate_scan_stats

from omniform.perception import LidarConfig
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

CFG = LidarConfig()
QUIET = CFG.noiseless()


def test_wall_is_one_segment_and_circle_is_a_circle() -> None:
    world = World.from_obstacles([
        {"segment": {"from": [-3.0, -1.5], "to": [4.0, -1.5]}},
        {"circle": {"center": [0.0, 2.5], "radius": 0.6}},
    ])
    radii = []
    rng = np.random.default_rng(0)
    for cfg in (QUIET, *[CFG] * 6):
        obs = perceive(scan_world(world, np.zeros((1, 1, 2)), cfg=cfg, rng=rng)[0, 0], cfg).obstacles
        wall, circ = sorted(obs.shapes, key=lambda s: s.kind != "polyline")
        assert wall.kind == "polyline" and wall.segments.shape[0] == 1
        assert circ.kind == "circle"
        radii.append(circ.radius)
        np.testing.assert_allclose(circ.center, [0.0, 2.5], atol=0.08)
    assert radii[0] == pytest.approx(0.6, abs=1e-6)
    assert abs(np.median(radii[1:]) - 0.6) < 0.05


def test_validation_counts_every_kind_of_no_return() -> None:
    raw = np.full(360, 2.0)
    raw[:5] = np.nan
    raw[5:8] = -1.0
    raw[8] = -np.inf
    raw[9] = 0.0
    r, stats = validate_scan_stats(raw, 360)
    assert np.isinf(r[:10]).all() and np.isfinite(r[10:]).all()
    assert (stats.nan, stats.negative, stats.out_of_range, stats.returns) == (5, 4, 1, 350)
    assert np.isnan(raw[0])  # the input is not modified
    assert validate_scan_stats([], 360)[1].empty


def test_known_radius_fit() -> None:
    ang = np.linspace(-0.6, 0.6, 9)
    pts = np.column_stack([2.0 - 0.1 * np.cos(ang), 1.0 + 0.1 * np.sin(ang)])
    np.testing.assert_allclose(fit_known_circle(pts, 0.1), [2.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(fit_known_circle(np.array([[1.0, 0.0]]), 0.1), [1.1, 0.0])
