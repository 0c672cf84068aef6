"""The environments give, bit for bit, the rollouts stored before their Python layer was made
faster (issue 16): every observation, reward, termination, truncation and ``info`` of the fixed-seed
cases of ``tests/envs/rollout.py``."""

from __future__ import annotations

import numpy as np
import pytest
from tests.envs.rollout import DATA, capture


@pytest.fixture(scope="module")
def got() -> dict[str, np.ndarray]:
    return capture()


@pytest.mark.parametrize("key", sorted(np.load(DATA).files))
def test_the_rollout_equals_the_stored_one(got: dict[str, np.ndarray], key: str) -> None:
    ref = np.load(DATA)[key]
    assert got[key].shape == ref.shape, key
    assert got[key].dtype == ref.dtype, key
    np.testing.assert_array_equal(got[key], ref, err_msg=key)


def test_the_cases_reach_the_outcomes_they_are_meant_to_cover(got: dict[str, np.ndarray]) -> None:
    # the vector case runs every episode to its end (reported once per episode)
    ends = got["vector/ends"]
    assert (ends.any(axis=1).sum(axis=0) == 1).all()
    assert (got["vector/outcome"] >= 0).sum() == 3
    # the rewards move (not a rollout of zeros)
    assert np.abs(got["random/reward"]).sum() > 0 and np.abs(got["reactive/reward"]).sum() > 0
