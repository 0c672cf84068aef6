"""The batch's start noise is, draw for draw, what ``np.random.default_rng(seed)`` gives each seed."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.simulation import seeds as SD  # noqa: N812
from omniform.simulation.engine import compile_scenario
from omniform.simulation.starts import draw_start, draw_starts

EDGE_SEEDS = [0, 1, 2, 7, 255, 256, 65535, 65536, 2**31 - 1, 2**31, 2**32 - 2, 2**32 - 1]


def test_pcg64_states_are_numpys_seeding():
    """The vectorized SeedSequence hash and PCG64 seeding against numpy's own, word for word."""
    seeds = EDGE_SEEDS + list(np.random.default_rng(5).integers(0, 2**32, 300))
    words = SD.pcg64_states(seeds)
    assert words.shape == (len(seeds), 4) and words.dtype == np.uint64
    for s, w in zip(seeds, words, strict=True):
        want = np.random.PCG64(int(s)).state["state"]
        assert int(w[0]) + (int(w[1]) << 64) == want["state"], s
        assert int(w[2]) + (int(w[3]) << 64) == want["inc"], s


@pytest.mark.parametrize("shape", [(4, 2), (3,), (100, 2)])
def test_standard_normals_equal_default_rng(shape):
    seeds = EDGE_SEEDS + list(range(1000, 1200))
    got = SD.standard_normals(seeds, shape)
    want = np.stack([np.random.default_rng(s).standard_normal(shape) for s in seeds])
    assert got.shape == (len(seeds), *shape)
    assert np.array_equal(got, want)


def test_seeds_beyond_one_word_small_batches_and_no_seeds():
    """Seeds ≥ 2³² and batches under FAST_FROM take numpy's own path (the same draws); a bad seed
    gets numpy's own error."""
    seeds = [3, 2**32, 2**40 + 17, *range(SD.FAST_FROM)]
    assert not SD.fast_seeds(seeds)
    want = np.stack([np.random.default_rng(s).standard_normal((2, 2)) for s in seeds])
    assert np.array_equal(SD.standard_normals(seeds, (2, 2)), want)
    small = list(range(50, 50 + SD.FAST_FROM - 1))
    want = np.stack([np.random.default_rng(s).standard_normal((4, 2)) for s in small])
    assert np.array_equal(SD.standard_normals(small, (4, 2)), want)
    assert SD.standard_normals([], (4, 2)).shape == (0, 4, 2)
    with pytest.raises(ValueError):
        SD.standard_normals([-1], (2,))


def test_other_layout_falls_back(monkeypatch):
    """Where the bit generator's memory is not the layout checked for, the draws are still numpy's."""
    monkeypatch.setattr(SD, "_state_words", lambda bits: None)
    seeds = list(range(11, 11 + 2 * SD.FAST_FROM))
    want = np.stack([np.random.default_rng(s).standard_normal((4, 2)) for s in seeds])
    assert np.array_equal(SD.standard_normals(seeds, (4, 2)), want)


def test_batch_starts_are_each_episodes_own():
    """draw_starts (fast draws, redraws included) gives each episode what draw_start gives it alone."""
    s = load_scenario("exp2-two-obstacles", ["robots.start_noise_sd=1.5"])
    c = compile_scenario(s)
    seeds = list(range(40, 140))
    radius = float(s.robots.radius)
    pos, redraws = draw_starts(c.start, 1.5, radius, c.world, c.offsets[0], seeds, 1000)
    assert redraws.sum() > 0  # the redraw path is exercised
    for k, seed in enumerate(seeds):
        one, r = draw_start(c.start, 1.5, radius, c.world, c.offsets[0], seed, 1000)
        assert np.array_equal(pos[k], one) and redraws[k] == r
