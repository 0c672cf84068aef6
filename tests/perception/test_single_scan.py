"""The single-scan perception (perception/single_scan.py) against the numpy reference ``perceive``."""

from __future__ import annotations

import numpy as np
import pytest
from tests.perception.reference import NeighbourTracker, perceive, slot_in_shapes

from omniform.perception import LidarConfig, NeighbourState, ScanError, ScanPerception
from omniform.simulation.sensors.lidar import episode_seeds, scan_world
from omniform.world.world import World

SQUARE = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.8], [0.0, 0.8]])
CLUTTER = World.from_obstacles(
    [
        {"circle": {"center": [2.5, 1.0], "radius": 0.5}},
        {"circle": {"center": [-2.0, 2.5], "radius": 0.3}},
        {"circle": {"center": [1.0, -1.2], "radius": 0.25}},
        {"polygon": [[-1.0, 3.0], [0.0, 3.0], [0.0, 4.0], [-1.0, 4.0]]},
        {"polygon": [[-2.5, -1.0], [-1.6, -0.4], [-2.2, 0.3]]},
        {"segment": {"from": [-6.0, -3.0], "to": [8.0, -3.0]}},
        {"segment": {"from": [-4.0, -3.0], "to": [-4.0, 7.0]}},
    ]
)


def _rot_rows(v: np.ndarray, yaw: float) -> np.ndarray:
    """Rows v (world axes) in a frame rotated by yaw: R(−yaw)·v."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


def _side_by_side(cfg: LidarConfig, seed: int, steps: int, broadcast: bool = False) -> dict[str, int]:
    """4 robots drift and turn through CLUTTER; every robot's scan goes through both implementations.
    With ``broadcast`` the trackers also get the others' own displacements (broadcast odometry).
    Returns how often each neighbour state and each slot answer occurred."""
    rng = np.random.default_rng(seed)
    pos = SQUARE + rng.normal(0.0, 0.05, size=(4, 2))
    yaw = rng.uniform(-np.pi, np.pi, size=4)
    vel = rng.normal(0.0, 0.12, size=(4, 2))  # per scan: the robots drift apart, tracks get lost
    spin = rng.normal(0.0, 0.1, size=4)
    others = [[j for j in range(4) if j != i] for i in range(4)]
    prior = [_rot_rows(pos[others[i]] - pos[i], yaw[i]) for i in range(4)]
    ref = [NeighbourTracker(others[i], prior[i]) for i in range(4)]
    fast = [ScanPerception(others[i], prior[i], cfg) for i in range(4)]
    seeds = episode_seeds(rng, 1)
    seen: dict[str, int] = {}
    for k in range(steps):
        scans = scan_world(CLUTTER, pos[None], yaw[None], cfg=cfg, seeds=seeds, step=k)[0]
        for i in range(4):
            motion = nbr = None
            if k > 0:  # the world displacement since the last scan, in the previous robot frame
                motion = (*_rot_rows(vel[i], yaw[i] - spin[i]), spin[i])
                if broadcast:
                    nbr = _rot_rows(vel[others[i]], yaw[i] - spin[i])
            # the goal slot anywhere around the robot: inside circles, near walls, in the open
            slot = rng.uniform(-4.0, 4.0, size=2)
            want = perceive(scans[i], cfg, ref[i], motion, neighbour_motion=nbr)
            got = fast[i].update(scans[i], motion, slot, 0.25, neighbour_motion=nbr)
            nb = want.neighbours
            assert nb is not None
            np.testing.assert_array_equal(got.states, nb.states)
            np.testing.assert_array_equal(got.valid, nb.valid)
            np.testing.assert_array_equal(got.cluster, nb.cluster)
            np.testing.assert_allclose(got.rel, nb.rel, atol=1e-9, rtol=0)
            assert got.closest.shape == want.obstacles.closest.shape
            np.testing.assert_allclose(got.closest, want.obstacles.closest, atol=1e-9, rtol=0)
            np.testing.assert_allclose(got.away, want.obstacles.away, atol=1e-9, rtol=0)
            blocked = slot_in_shapes(want, slot, 0.25)
            assert got.blocked == blocked, (k, i, slot)
            for s in nb.states:
                seen[NeighbourState(int(s)).name] = seen.get(NeighbourState(int(s)).name, 0) + 1
            seen[f"blocked={blocked}"] = seen.get(f"blocked={blocked}", 0) + 1
        pos = pos + vel
        yaw = yaw + spin
    return seen


def test_same_neighbours_obstacles_and_slot_answers_as_perceive() -> None:
    seen = _side_by_side(LidarConfig(), seed=3, steps=16)
    # the run went through tracked, coasting and lost neighbours, and both slot answers
    assert {"TRACKED", "COASTING", "LOST"} <= set(seen), seen
    assert seen["blocked=True"] >= 3 and seen["blocked=False"] >= 3, seen


def test_same_results_with_the_neighbours_broadcast_motion() -> None:
    seen = _side_by_side(LidarConfig(), seed=5, steps=10, broadcast=True)
    # lost tracks were re-acquired from their dead-reckoned estimates, the branch the broadcast adds
    assert {"TRACKED", "COASTING", "LOST", "RECOVERED"} <= set(seen), seen


def test_same_results_noise_free_with_a_mounted_lidar() -> None:
    cfg = LidarConfig(mount_offset=(0.05, -0.02), mount_yaw=0.3).noiseless()
    seen = _side_by_side(cfg, seed=4, steps=8)
    assert seen.get("TRACKED", 0) > 0


def test_slot_inside_a_fitted_circle_but_far_from_its_returns() -> None:
    # one round obstacle ahead: its centre is 0.6 m behind the returns, beyond any point margin
    cfg = LidarConfig().noiseless()
    world = World.from_obstacles([{"circle": {"center": [2.0, 0.0], "radius": 0.6}}])
    r = scan_world(world, np.zeros((1, 1, 2)), cfg=cfg)[0, 0]
    sp = ScanPerception([], np.zeros((0, 2)), cfg)
    want = perceive(r, cfg)
    assert [s.kind for s in want.obstacles.shapes] == ["circle"]
    # (2, 0.65): 0.65 < 0.6 + 0.1 from the centre, but ≈ 0.2 m from the nearest return (the tangent
    # point at ≈ (1.82, 0.57)), so only the fitted circle blocks it
    for slot, inside in (((2.0, 0.0), True), ((2.0, 0.65), True), ((2.0, 0.75), False), ((-2.0, 0.0), False)):
        assert sp.update(r, slot=slot, margin=0.1).blocked is inside, slot
        assert slot_in_shapes(want, np.array(slot), 0.1) is inside
    res = sp.update(r)
    assert res.blocked is None
    assert res.closest.shape == (1, 2)
    np.testing.assert_allclose(res.closest[0], [1.4, 0.0], atol=1e-6)  # 2.0 − 0.6 along +x


def test_lost_and_recovered_like_the_reference_tracker() -> None:
    cfg = LidarConfig().noiseless()
    empty = World.from_obstacles([])
    line = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.0]])  # robot 2 hidden behind robot 1
    visible = np.array([[0.0, 0.0], [0.8, 0.0], [1.6, 0.4]])
    prior = visible[1:] - visible[0]
    sp = ScanPerception([1, 2], prior, cfg)
    tr = NeighbourTracker([1, 2], prior)
    seq = []
    for p in [visible, line, line, line, visible]:
        r = scan_world(empty, p[None], cfg=cfg)[0, 0]
        got = sp.update(r)
        want = perceive(r, cfg, tr).neighbours
        assert want is not None
        np.testing.assert_array_equal(got.states, want.states)
        seq.append(int(got.states[1]))
    assert seq == [
        NeighbourState.TRACKED,
        NeighbourState.COASTING,
        NeighbourState.COASTING,
        NeighbourState.LOST,
        NeighbourState.RECOVERED,
    ]
    np.testing.assert_allclose(got.rel[1], [1.6, 0.4], atol=1e-9)


def test_bad_scans_are_clear_errors_and_no_data_is_no_return() -> None:
    cfg = LidarConfig()
    sp = ScanPerception([1], np.array([[0.8, 0.0]]), cfg)
    with pytest.raises(ScanError, match="359 beams but the lidar is configured for 360"):
        sp.update(np.ones(359))
    with pytest.raises(ScanError, match="one-dimensional"):
        sp.update(np.ones((2, 180)))
    with pytest.raises(ScanError, match="not numbers"):
        sp.update(["a"] * 360)
    with pytest.raises(ValueError, match=r"neighbour_motion must be \(1, 2\)"):
        sp.update(np.ones(360), neighbour_motion=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="1 neighbour ids but 2 predicted"):
        ScanPerception([1], np.zeros((2, 2)), cfg)
    for scan in ([], np.full(360, np.nan), -np.ones(360)):
        res = sp.update(scan)
        assert res.closest.shape == (0, 2)
    assert not res.valid.any()
