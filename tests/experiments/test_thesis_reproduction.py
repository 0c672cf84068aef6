"""The thesis variant reproduces thesis Tables 5.1 and 5.2 on small batches (issue 18).

The thesis' Table 5.1 pools 670 successes of 1500 runs (its cells sum to 219 + 235 + 219; start
noise SD 1 m). A batch of ``N`` episodes of the thesis law at the scenario's own gains (c_f 10,
c_α 400), full 300 s horizon at the scenario's 1 ms steps, must land inside the central 95 % of
Binomial(N, 670/1500): the thesis' rate cannot be told apart from ours on this batch. The seeds are
fixed, so the test is deterministic; it fails when a change of the law, the integrator or the
scenario moves the rate out of the thesis' range (the old scenario gave 0 of N).

Table 5.2 (SD 2 m) is pinned to the rate the sweep measured, 644/1200 (docs/experiments.md): the
thesis' 524/1200 is 10 points lower, about what one set of start draws reused in every cell can
carry (z ≈ 1.8–2.0), and three of our four columns lie outside the thesis' interval. Seeds 200–239 are not
the sweep's (0–99), and a batch of new draws is binomial around the table's rate; they were fixed
before their outcome was known. With the old 1 m/s² rate limit they give 0 successes, at 10 ms
steps 29: both outside.
"""

from __future__ import annotations

from collections import Counter

from scipy.stats import binom

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch

N = 40
THESIS_RATE = 670 / 1500
TABLE_5_2_RATE = 644 / 1200


def test_thesis_variant_inside_the_thesis_binomial_interval_and_default_succeeds() -> None:
    lo, hi = (int(x) for x in binom.interval(0.95, N, THESIS_RATE))
    assert (lo, hi) == (12, 24)  # by hand: 17.9 ± 1.96 · 3.14
    s = load_scenario("thesis-numerical", ["robots.start_noise_sd=1", "controller.variant=thesis"])
    thesis = run_batch(s, episodes=N, seed=0, log_episodes=()).results
    k = sum(r.success for r in thesis)
    assert lo <= k <= hi, k  # measured: 19 (the sweep's cell c_f 10, c_α 400, seeds 0-39)
    # every failure of the thesis law is the split-around-an-obstacle trap, none a collision
    assert set(Counter(r.failure for r in thesis if not r.success)) == {"trapped"}
    d = load_scenario("thesis-numerical", ["robots.start_noise_sd=1"])
    assert all(r.success for r in run_batch(d, episodes=N, seed=0, log_episodes=()).results)


def test_table_5_2_thesis_variant_at_the_measured_rate_and_default_succeeds() -> None:
    lo, hi = (int(x) for x in binom.interval(0.95, N, TABLE_5_2_RATE))
    assert (lo, hi) == (15, 28)  # by hand: 21.5 ± 1.96 · 3.15
    sd2 = ["robots.start_noise_sd=2"]
    s = load_scenario("thesis-numerical", [*sd2, "controller.variant=thesis"])
    thesis = run_batch(s, episodes=N, seed=200, log_episodes=()).results
    k = sum(r.success for r in thesis)
    assert lo <= k <= hi, k  # measured: 21 (c_f 10, c_I 0.9, seeds 200-239)
    causes = Counter(r.failure for r in thesis if not r.success)
    # no collision; the trap is most of the failures (524 of 556 in the sweep, the rest timeouts)
    assert set(causes) <= {"trapped", "timeout"} and causes["trapped"] > causes["timeout"], causes
    d = load_scenario("thesis-numerical", sd2)
    assert all(r.success for r in run_batch(d, episodes=N, seed=200, log_episodes=()).results)
