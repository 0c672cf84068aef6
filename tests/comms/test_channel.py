"""The links' model against numbers computed here: loss rates and burst lengths within their
binomial / geometric intervals, delays to the step, the newest message winning, max_age."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.comms import channel as C  # noqa: N812
from omniform.comms import team as T  # noqa: N812
from omniform.comms.plan import NEVER, comms_params
from omniform.config import load_scenario
from omniform.formation.graph import neighbour_table

STEPS = 20_000
Z = 3.3  # two-sided 99.9 %


def _pair_links(**comms: float) -> tuple:
    """Two robots, one edge: (scenario, params, nbr, cnt, chan, team)."""
    over = [f"comms.{k}={v}" for k, v in comms.items()]
    s = load_scenario("exp2-two-obstacles", over)
    prm = comms_params(s)
    nbr, w, cnt = neighbour_table(2, np.array([[0, 1]]), np.ones(1))
    chan = C.new_channel(2, 1, 1, prm)
    return prm, nbr, cnt, chan, T.new_team(w)


def _run(prm, nbr, cnt, chan, team, steps: int, seed: int = 5) -> np.ndarray:
    """Step the links; (steps, 2) the send step each receiver holds after each step (−1: none)."""
    fail = np.full(2, NEVER, dtype=np.int64)
    tag = -np.ones((2, 1), dtype=np.int64)
    held = np.zeros((steps, 2), dtype=np.int64)
    msgs = np.zeros((2, 1))
    for t in range(steps):
        msgs[:, 0] = t  # the content is the send step
        T.exchange(t, msgs, nbr, cnt, tag, fail, chan, team, prm, seed)
        held[t] = chan[4][:, 0]
        # the content held is the one sent at the held step
        ok = held[t] >= 0
        assert np.array_equal(chan[3][ok, 0, 0], held[t][ok].astype(float))
    return held


def _loss_runs(delivered: np.ndarray) -> tuple[int, list[int]]:
    """Lost messages and the lengths of the runs of lost ones, in a (steps,) delivered sequence."""
    runs: list[int] = []
    cur = 0
    for d in delivered:
        if not d:
            cur += 1
        elif cur:
            runs.append(cur)
            cur = 0
    if cur:
        runs.append(cur)
    return int((~delivered).sum()), runs


def test_bernoulli_loss_rate_and_runs_match_the_configured_rate() -> None:
    prm, nbr, cnt, chan, team = _pair_links(loss=0.2)
    held = _run(prm, nbr, cnt, chan, team, STEPS)
    delivered = held == np.arange(STEPS)[:, None]  # zero delay: delivered iff held now
    m = delivered.size
    lost, runs = _loss_runs(delivered[:, 0])
    lost1, runs1 = _loss_runs(delivered[:, 1])
    rate = (lost + lost1) / m
    assert abs(rate - 0.2) <= Z * math.sqrt(0.2 * 0.8 / m)
    # runs of independent losses are geometric with mean 1/(1 - p)
    allruns = np.array(runs + runs1)
    mean_run = 1 / 0.8
    assert abs(allruns.mean() - mean_run) <= Z * math.sqrt(0.2 / 0.8**2 / len(allruns))
    # the channel's own counters say the same
    stats = chan[6]
    assert stats[C.N_SENT] == m and stats[C.N_LOST] == lost + lost1 and stats[C.N_RUNS] == len(allruns)


@pytest.mark.parametrize(("loss", "burst"), [(0.2, 4.0), (0.05, 10.0), (0.5, 2.0)])
def test_gilbert_elliott_gives_the_configured_rate_and_mean_burst(loss: float, burst: float) -> None:
    prm, nbr, cnt, chan, team = _pair_links(loss=loss, burst=burst)
    steps = 60_000
    held = _run(prm, nbr, cnt, chan, team, steps, seed=11)
    delivered = held == np.arange(steps)[:, None]
    lost, runs = 0, []
    for r in range(2):
        lo, ru = _loss_runs(delivered[:, r])
        lost += lo
        runs += ru
    m = delivered.size
    # the chain's states are correlated: the variance of the rate grows by (1 + ρ)/(1 − ρ), ρ its
    # lag-one correlation 1 − P(g→b) − P(b→g)
    p_bg = 1 / burst
    p_gb = loss / (burst * (1 - loss))
    rho = 1 - p_gb - p_bg
    sd = math.sqrt(loss * (1 - loss) / m * (1 + rho) / (1 - rho))
    assert abs(lost / m - loss) <= Z * sd
    # a run of losses ends with probability 1/burst per message: geometric, mean burst
    sd_run = math.sqrt(burst * (burst - 1) / len(runs))
    assert abs(np.mean(runs) - burst) <= Z * sd_run


def test_a_delay_delivers_each_message_exactly_k_steps_later() -> None:
    prm, nbr, cnt, chan, team = _pair_links(delay=0.05)  # dt 0.01: 5 steps
    assert prm[C.C_DT] == 0.01
    held = _run(prm, nbr, cnt, chan, team, 200)
    t = np.arange(200)
    assert (held[:5] == -1).all()  # nothing arrived yet
    assert (held[5:] == (t[5:] - 5)[:, None]).all()


def test_jitter_keeps_the_lag_in_its_bounds_and_the_newest_message_wins() -> None:
    prm, nbr, cnt, chan, team = _pair_links(delay=0.03, jitter=0.05)
    held = _run(prm, nbr, cnt, chan, team, 5000)
    t = np.arange(5000)[:, None]
    lag = t - held
    assert lag[10:].min() >= 3 and lag[10:].max() <= 8
    assert (np.diff(held[10:], axis=0) >= 0).all()  # never an older message after a newer one
    assert len(np.unique(lag[10:])) >= 4  # the lag does vary


def test_a_link_older_than_max_age_is_not_fresh() -> None:
    prm, nbr, cnt, chan, team = _pair_links(delay=0.05, max_age=0.1)
    _run(prm, nbr, cnt, chan, team, 50)
    assert C.fresh(49, 0, 0, chan, prm)
    # nothing more is sent: the held message (sent at 44) ages past 0.1 s after step 54
    assert C.fresh(54, 0, 0, chan, prm) and not C.fresh(55, 0, 0, chan, prm)


def test_the_same_seed_draws_the_same_losses_and_another_seed_others() -> None:
    a = _run(*_pair_links(loss=0.3), 2000, seed=1)
    b = _run(*_pair_links(loss=0.3), 2000, seed=1)
    c = _run(*_pair_links(loss=0.3), 2000, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
