"""The robot's own placement error taken out of the start prior (perception.registration): the
shift found against hand-made constellations, and what it changes for a tight grid in lidar mode."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import scenario_from_dict
from omniform.perception.registration import STEP, prior_shift
from omniform.simulation.engine import run_batch

# a 4 × 4 grid at 0.9 m seen from its corner robot: the other 15 offsets
GRID = np.array([[0.9 * (k % 4), 0.9 * (k // 4)] for k in range(1, 16)], dtype=float)
NONE = np.zeros(15, dtype=bool)
ALL = np.ones(15, dtype=bool)


def test_the_common_shift_of_every_prediction_is_found_on_its_grid() -> None:
    # the robot stands 0.3 m left of and 0.2 m below its nominal place: every teammate appears
    # shifted by (+0.3, +0.2); a shift of a whole spacing is outside ± gate/2 = 0.5 m
    rng = np.random.default_rng(3)
    centres = GRID + np.array([0.3, 0.2]) + rng.normal(0.0, 0.01, GRID.shape)
    sx, sy = prior_shift(GRID, ALL, NONE, np.zeros_like(GRID), centres, 0.5)
    assert abs(sx - 0.3) <= STEP / 2 + 1e-9 and abs(sy - 0.2) <= STEP / 2 + 1e-9
    # occluded teammates (half the clusters missing) do not move it
    sx, sy = prior_shift(GRID, ALL, NONE, np.zeros_like(GRID), centres[::2], 0.5)
    assert abs(sx - 0.3) <= STEP / 2 + 1e-9 and abs(sy - 0.2) <= STEP / 2 + 1e-9
    # no shift when the robot stands where it should (the smallest shift wins a tie)
    assert prior_shift(GRID, ALL, NONE, np.zeros_like(GRID), GRID.copy(), 0.5) == (0.0, 0.0)


def test_tracked_teammates_give_the_shift_as_their_mean_offset_capped_at_the_radius() -> None:
    seen = np.zeros(15, dtype=bool)
    seen[:3] = True
    now = GRID.copy()
    now[:3] += np.array([[0.1, -0.2], [0.3, 0.0], [0.2, -0.1]])  # mean (0.2, -0.1)
    assert prior_shift(GRID, ~seen, seen, now, np.zeros((0, 2)), 0.5) == pytest.approx((0.2, -0.1))
    now[:3] += 2.0  # far off: the shift is capped at the radius, along the mean
    sx, sy = prior_shift(GRID, ~seen, seen, now, np.zeros((0, 2)), 0.5)
    assert np.hypot(sx, sy) == pytest.approx(0.5)
    assert np.arctan2(sy, sx) == pytest.approx(np.arctan2(1.9, 2.2))


def test_a_tight_grid_in_lidar_mode_finds_its_teammates_from_noisy_starts() -> None:
    # 16 robots 0.9 m apart put down with SD 0.2 m: before the shift, a robot placed more than half
    # a spacing off took its neighbour for every teammate (3 of these 6 episodes failed)
    s = scenario_from_dict({
        "robots": {"start_centroid": [0.0, 0.0], "start_noise_sd": 0.2},
        "formation": {"shape": {"type": "grid", "n": 16, "spacing": 0.9}, "graph": "delaunay"},
        "goal": {"position": [18.0, 0.0]}, "sim": {"t_max": 45}, "sensing": {"mode": "lidar"},
    })
    res = run_batch(s, episodes=6, seed=5, log_episodes=()).results
    assert sum(r.success for r in res) >= 5, [r.failure for r in res]
