"""The lidar perception's quality keys, scan by scan (``simulation.sensors.quality.score_scan``),
against errors worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.simulation.sensors.quality import score_scan


def _tables() -> dict[str, np.ndarray]:
    """Two robots 1 m apart on the x axis, each tracking the other in row 0; one obstacle point."""
    return {
        "pos": np.array([[[0.0, 0.0], [1.0, 0.0]]]),
        "nbr": np.array([[1], [0]]),
        "slot_ok": np.ones((2, 1), dtype=np.bool_),
        "slot_track": np.zeros((2, 1), dtype=np.int64),
        # robot 0 sees robot 1 0.1 m off, robot 1 sees robot 0 0.3 m off
        "scan_rel": np.array([[[[1.0, 0.1]], [[-1.0, 0.3]]]]),
        "scan_valid": np.ones((1, 2, 1), dtype=np.bool_),
        "counts": np.zeros((1, 5), dtype=np.int64),
        "nb_sum": np.zeros(1),
        "nb_max": np.zeros(1),
        # robot 0's true closest obstacle point (0.5, 0.5) at 0.7071 m; robot 1's at 5 m (out of range)
        "closest": np.array([[[[0.5, 0.5, math.sqrt(0.5)]], [[3.0, 4.0, 5.0]]]]),
        # robot 0 perceives (0.5, 0.6): away = p − q = (−0.5, −0.6); robot 1 perceives nothing
        "away": np.array([[[[-0.5, -0.6]], [[0.0, 0.0]]]]),
        "count": np.array([[1, 0]], dtype=np.int64),
        "ob_sum": np.zeros(1),
        "ob_n": np.zeros(1, dtype=np.int64),
        "ob_max": np.zeros(1),
    }


def _score(t: dict[str, np.ndarray], active: bool = True) -> None:
    score_scan(
        t["pos"], np.array([active]), t["nbr"], t["slot_ok"], t["slot_track"], t["scan_rel"], t["scan_valid"],
        0.25, t["counts"], t["nb_sum"], t["nb_max"], t["closest"], 1.0, 0.05, t["away"], t["count"],
        t["ob_sum"], t["ob_n"], t["ob_max"],
    )  # fmt: skip


def test_good_false_and_missed_neighbours_and_obstacle_errors() -> None:
    t = _tables()
    _score(t)
    # samples, missed, false (0.3 > 0.25), good, robot-scans
    assert t["counts"][0].tolist() == [2, 0, 1, 1, 2]
    assert t["nb_sum"][0] == pytest.approx(0.1) and t["nb_max"][0] == pytest.approx(0.1)
    # robot 0's obstacle point is 0.1 m off; robot 1's true point is beyond the scoring range
    assert t["ob_n"][0] == 1 and t["ob_sum"][0] == pytest.approx(0.1) and t["ob_max"][0] == pytest.approx(0.1)
    # a second scan: robot 1's track lost (missed), robot 0 perceives no obstacle (its distance counts)
    t["scan_valid"][0, 1, 0] = False
    t["count"][0, 0] = 0
    _score(t)
    assert t["counts"][0].tolist() == [4, 1, 1, 2, 4]
    assert t["nb_sum"][0] == pytest.approx(0.2)
    assert t["ob_n"][0] == 2
    assert t["ob_sum"][0] == pytest.approx(0.1 + math.sqrt(0.5))
    assert t["ob_max"][0] == pytest.approx(math.sqrt(0.5))


def test_an_ended_episode_is_not_scored() -> None:
    t = _tables()
    _score(t, active=False)
    assert not t["counts"].any() and t["ob_n"][0] == 0 and t["nb_sum"][0] == t["ob_sum"][0] == 0.0
