"""Identification of teammates by their broadcast motion (perception/identify.py), compiled and the
numpy reference side by side, on hand-built noise-free scans."""

from __future__ import annotations

import numpy as np
import pytest
from tests.perception.reference import BatchPerception

from omniform.perception import FastPerception, LidarConfig, NeighbourState, TrackerParams
from omniform.simulation.sensors.lidar import scan_world
from omniform.world.world import World

QUIET = LidarConfig().noiseless()
POST = World.from_obstacles([{"circle": {"center": [-1.2, -1.0], "radius": 0.1}}])  # robot-sized decoy
#: no start prediction at all: a teammate never seen is identified by its motion only
BLIND = TrackerParams(shroud_radius=QUIET.shroud_radius, acquire_gate=0.0)
STEP = 0.15  # m per scan


def _run(kind: type, paths: np.ndarray, start: np.ndarray, params: TrackerParams = BLIND,
         told: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robot 0 at the origin watches robots 1 and 2 walk ``paths`` (scans, 2, 2), one scan per row,
    each telling its displacement. Returns robot 0's track states (scans, 2), valid (scans, 2),
    estimate errors (scans, 2; NaN when not valid) and, for the compiled tracker, the ambiguity
    flags (scans, 2)."""
    n_scans = paths.shape[0]
    p = kind(1, [[1, 2], [0, 2], [0, 1]], np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]), QUIET,
             tracker_params=params, start=start)
    states = np.zeros((n_scans, 2), dtype=np.int64)
    valid = np.zeros((n_scans, 2), dtype=bool)
    err = np.full((n_scans, 2), np.nan)
    amb = np.zeros((n_scans, 2), dtype=bool)
    for k in range(n_scans):
        pos = np.vstack([[0.0, 0.0], paths[k]])[None]
        nm = None
        motion = None
        if k:
            motion = np.zeros((1, 3, 3))
            d = paths[k] - paths[k - 1]  # world = every robot's frame (yaw 0); robot 0 stands still
            nm = np.zeros((1, 3, 2, 2))
            nm[0, 0] = d if told else np.nan
        rel, ok, _, _ = p.update(scan_world(POST, pos, cfg=QUIET, step=k), motion, neighbour_motion=nm)
        if isinstance(p, FastPerception):
            states[k] = p.states[0, 0, :2]
            amb[k] = p.ambiguous()[0, 0]
        else:
            states[k] = p.trackers[0][0].states
        valid[k] = ok[0, 0]
        e = np.hypot(*(rel[0, 0] - paths[k]).T)
        err[k] = np.where(ok[0, 0], e, np.nan)
    return states, valid, err, amb


def _walk(first: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """(len(steps) + 1, 2, 2) positions from ``first`` (2, 2) and per-scan displacements (S, 2, 2)."""
    return np.concatenate([first[None], first[None] + np.cumsum(steps, axis=0)])


FIRST = np.array([[1.5, -0.5], [-0.5, 1.5]])
#: robot 1 walks +x, robot 2 walks +y, STEP per scan
APART = _walk(FIRST, np.tile([[STEP, 0.0], [0.0, STEP]], (9, 1, 1)))
#: both start somewhere else than the prediction says: their expected places swapped
SWAPPED = np.array([[0.0, 0.0], [-0.5, 1.5], [1.5, -0.5]])


@pytest.mark.parametrize("kind", [FastPerception, BatchPerception])
def test_teammates_are_identified_by_their_motion_without_a_prior(kind: type) -> None:
    states, valid, err, _ = _run(kind, APART, SWAPPED)
    # By hand: the hypotheses start on the 2nd scan (k = 1, the first told displacement), on both
    # robots and on the post, with no evidence. Each scan the true one gains STEP = 0.15 m. The
    # other robot drifts from a hypothesis by |(0.15, 0) − (0, 0.15)| = 0.21 > 0.2 m at once; the
    # post's stays within the gate for one scan (0.15 m, +0.15 evidence) and is missed after, a new
    # one seeded on the post does the same, so the runner-up keeps 0.15 m. The lead
    # 0.15·(k − 1) − 0.15 reaches 0.5 m first at k = 6 (0.6 m; 0.45 m at k = 5).
    assert not valid[:6].any()
    assert (states[:6] == NeighbourState.LOST).all()
    assert (states[6:] == NeighbourState.TRACKED).all()
    # the right identities: each track on its own robot, not on the other or the post
    assert np.nanmax(err[6:]) < 0.02


def test_the_compiled_identification_is_the_reference_one() -> None:
    right = np.vstack([[0.0, 0.0], FIRST])
    for start, params in ((SWAPPED, BLIND), (right, TrackerParams(shroud_radius=0.1))):
        fast = _run(FastPerception, APART, start, params)
        ref = _run(BatchPerception, APART, start, params)
        np.testing.assert_array_equal(fast[0], ref[0])
        np.testing.assert_allclose(fast[2], ref[2], atol=1e-9)


@pytest.mark.parametrize("kind", [FastPerception, BatchPerception])
def test_a_wrong_start_prediction_is_undone_by_the_teammates_odometry(kind: type) -> None:
    # the start prediction (acquire_gate 2.5 m here) takes each robot for the other at the
    # first scan; the anchors dead-reckoned with their odometry leave the clusters by 0.21 m a scan,
    # so after lost_after = 3 strikes (k = 1, 2, 3) the identities are dropped and found again by motion
    params = TrackerParams(shroud_radius=0.1, acquire_gate=2.5)
    states, _, err, _ = _run(kind, APART, SWAPPED, params)
    assert (states[:3] != NeighbourState.LOST).all() and np.nanmin(err[0]) > 2.0  # wrong at first
    assert (states[3] == NeighbourState.LOST).all()
    assert (states[-1] == NeighbourState.TRACKED).all()
    assert np.nanmax(err[-1]) < 0.02


def test_ambiguous_identity_holds_the_neighbour_until_the_motions_differ() -> None:
    # robots 1 and 2 walk side by side (+x) for 8 scans, then robot 2 turns to +y
    together = np.tile([[STEP, 0.0], [STEP, 0.0]], (8, 1, 1))
    apart = np.tile([[STEP, 0.0], [0.0, STEP]], (8, 1, 1))
    paths = _walk(FIRST, np.concatenate([together, apart]))
    states, valid, err, amb = _run(FastPerception, paths, SWAPPED)
    # while side by side both clusters move exactly like either teammate: the identity is ambiguous
    # once both hypotheses hold 0.5 m of evidence (k = 1 + 0.5/0.15 → k = 5), and the fallback holds
    # the neighbour: not valid (the controller does not act on a guess), never a false estimate
    assert amb[5:9].all() and not amb[:4].any()
    assert not valid[:12].any()
    # after the turn (k = 9) the other robot drifts 0.21 m a scan off each wrong hypothesis: missed
    # on k = 9, 10, 11 (lost_after = 3 misses are bridged, as an occlusion), dropped on the 4th,
    # k = 12; the true one then leads by far more than 0.5 m and is identified on that scan
    assert amb[9:12].all()
    assert (states[12:] == NeighbourState.TRACKED).all() and not amb[12:].any()
    assert np.nanmax(err[12:]) < 0.02
    ref = _run(BatchPerception, paths, SWAPPED)
    np.testing.assert_array_equal(states, ref[0])


def test_no_broadcast_no_identification_by_motion() -> None:
    # a teammate that tells nothing (NaN rows) is never identified by motion: without a start
    # prediction it stays LOST, as the reference
    states, valid, _, _ = _run(FastPerception, APART, SWAPPED, told=False)
    assert not valid.any()
    ref = _run(BatchPerception, APART, SWAPPED, told=False)
    np.testing.assert_array_equal(states, ref[0])
