"""The lidar sensing's broadcast odometry through the comms model (``simulation.sensors.relay``):
the told displacement against hand-computed ones (a delayed window; zero when stale or dead), the
loss rate within its binomial interval, and the sensing unchanged when the links change nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.comms.plan import NEVER, comms_params
from omniform.config import load_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.sensors import lidar_sensing
from omniform.simulation.sensors.relay import OdometryRelay

DT = 0.01
OTHERS = np.array([[1], [0]])  # two robots: each one's only teammate


def _relay(*sets: str, fail: tuple[int, int] = (NEVER, NEVER)) -> OdometryRelay:
    s = load_scenario("exp2-two-obstacles", list(sets))
    return OdometryRelay(1, OTHERS, comms_params(s), np.array(fail, dtype=np.int64), np.array([7]))


def _accelerating(step: int) -> np.ndarray:
    """(1, 2, 2) positions at ``step``: robot 0 at rest, robot 1 at x = a t² / 2, a = 0.4 m/s²."""
    t = step * DT
    return np.array([[[0.0, 0.0], [0.2 * t * t, 0.0]]])


def test_delayed_odometry_tells_the_displacement_over_the_shifted_window() -> None:
    # 50 ms delay = 5 steps: at step s, robot 0 holds robot 1's position of step s − 5; the anchor
    # is what it held at the scan (step 100), so told = x(s − 5) − x(95)
    relay = _relay("comms.delay=0.05")
    act = np.ones(1, dtype=bool)
    for s in range(0, 131):
        told = relay.step(s, _accelerating(s), act, at_scan=s == 100)
        if s == 100:
            told[...] = 0.0  # as the sensing does after using it at the scan
    x = lambda k: 0.2 * (k * DT) ** 2  # noqa: E731
    assert told[0, 0, 0, 0] == pytest.approx(x(125) - x(95), abs=1e-12)
    assert told[0, 0, 0, 1] == 0.0
    assert told[0, 1, 0, 0] == 0.0  # robot 0 stands still
    # the exact displacement since the scan, for comparison: the window lags by the delay
    shift = 0.2 * DT**2 * (130**2 - 125**2 - 100**2 + 95**2)
    assert x(130) - x(100) - told[0, 0, 0, 0] == pytest.approx(shift)


def test_a_dead_teammate_goes_stale_and_tells_nothing() -> None:
    # robot 1 dies at step 120 (sends nothing from then): after max_age (0.5 s) its link is stale
    relay = _relay("comms.delay=0.01", fail=(NEVER, 120))
    act = np.ones(1, dtype=bool)
    moving = lambda s: np.array([[[0.0, 0.0], [0.5 * s * DT, 0.0]]])  # noqa: E731
    seen = {}
    for s in range(0, 200):
        told = relay.step(s, moving(s), act, at_scan=s == 100)
        if s == 100:
            told[...] = 0.0
        seen[s] = told[0, 0, 0, 0]
    # fresh until its last message (sent at 119, held from 120) is older than 0.5 s
    assert seen[150] == pytest.approx(0.5 * (119 - 99) * DT)
    assert seen[169] == pytest.approx(0.5 * (119 - 99) * DT)
    assert seen[171] == 0.0 and seen[199] == 0.0


def test_loss_rate_of_the_odometry_links_is_the_scenarios() -> None:
    relay = _relay("comms.loss=0.2")
    act = np.ones(1, dtype=bool)
    steps = 20_000
    for s in range(steps):
        relay.step(s, _accelerating(s % 100), act, at_scan=s % 18 == 0)
    ex = relay.episode_extras(0)
    sent, lost = ex["odometry_messages_sent"], ex["odometry_messages_lost"]
    assert sent == 2 * steps
    sd = math.sqrt(0.2 * 0.8 / sent)
    assert abs(lost / sent - 0.2) < 3.3 * sd


def _lidar(*sets: str) -> object:
    return load_scenario("exp2-two-obstacles", ["sensing.mode=lidar", "sim.t_max=12", *sets])


def test_links_that_change_nothing_leave_the_lidar_run_as_it_was(monkeypatch: pytest.MonkeyPatch) -> None:
    # comms on (a failure after the horizon) but no loss and no delay: the relay hears every
    # position at once, so the run is the run with the exact broadcast, to the last bit
    s = _lidar("comms.failures=[{robot: 0, at: 1000}]")
    a = run_batch(s, episodes=2, seed=3, log_episodes=(0,))
    assert a.results[0].extras["odometry_messages_lost"] == 0
    monkeypatch.setattr(lidar_sensing, "OdometryRelay", lambda *args, **kw: None)
    b = run_batch(s, episodes=2, seed=3, log_episodes=(0,))
    assert "odometry_messages_sent" not in b.results[0].extras
    np.testing.assert_array_equal(a.trajectories[0].positions, b.trajectories[0].positions)


def test_lossy_late_odometry_reaches_the_goal_and_reports_its_losses() -> None:
    r = run_batch(_lidar("sim.t_max=60", "comms.loss=0.2", "comms.delay=0.1"), episodes=2, seed=1000,
                  log_episodes=()).results
    assert all(x.success for x in r), [x.failure for x in r]
    for x in r:
        rate = x.extras["odometry_messages_lost"] / x.extras["odometry_messages_sent"]
        assert 0.18 < rate < 0.22
