"""A run's memory is estimated before it is allocated, refused when it cannot fit, and only what runs
is allocated for an unlogged episode."""

from __future__ import annotations

import time
import tracemalloc

import pytest

from omniform.config import load_scenario
from omniform.simulation import budget
from omniform.simulation.budget import MemoryBudgetError, check_run, run_needs
from omniform.simulation.engine import run_batch


def test_the_estimate_counts_offsets_logs_episodes_and_costmaps() -> None:
    s = load_scenario("moving-crossing", ["sim.t_max=100", "sim.dt=0.01", "controller.type=dwa"])
    k = len(s.world.obstacles)
    n = s.n_robots
    steps = 10_000
    needs = {what.split(" (")[0].split(" over")[0]: b for what, b, _ in run_needs(s, 50, 2)}
    assert needs["episode results"] == 50 * n * budget.EPISODE_BYTES_PER_ROBOT
    assert needs["obstacle offsets"] == 16 * k * (steps + 1)
    rows = steps // 10 + 1
    assert needs["2 logged trajectories"] == pytest.approx(2 * 8 * rows * (9 * n + 2) * budget.LOG_COPIES)
    # 6 m costmap at 0.05 m: 120 x 120 cells, 17 bytes each, per robot of every episode
    assert needs["DWA costmaps"] == 50 * n * 120 * 120 * 17


def test_a_run_that_cannot_fit_is_refused_with_the_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    s = load_scenario("thesis-numerical", ["sim.dt=0.01"])  # the 300 s horizon in 30,000 steps
    monkeypatch.setattr(budget, "available_bytes", lambda: 100_000_000)
    # 4 robots x 700 B = 2.8 kB per episode: 28,000 episodes fit in 80 % of 100 MB, 30,000 do not
    check_run(s, 28_000, [])
    t0 = time.perf_counter()
    with pytest.raises(MemoryBudgetError) as err:
        run_batch(s, episodes=30_000, log_episodes=())
    assert time.perf_counter() - t0 < 1.0  # refused before anything was allocated or run
    msg = str(err.value)
    # 30,000 x 2.8 kB = 84 MB, plus 2 static obstacles x 30,001 steps x 16 B = 0.96 MB
    assert "needs about 0.085 GB" in msg and "episode results 0.084 GB" in msg
    assert "but 0.1 GB are available" in msg
    assert msg.endswith("fewer --episodes (or sim.episodes)")


def test_long_horizons_name_the_horizon(monkeypatch: pytest.MonkeyPatch) -> None:
    s = load_scenario("moving-crossing", ["sim.t_max=100000"])  # 10^7 steps, every obstacle tabulated
    monkeypatch.setattr(budget, "available_bytes", lambda: 200_000_000)
    with pytest.raises(MemoryBudgetError, match=r"obstacle offsets over 10000000 steps .* sim.t_max"):
        check_run(s, 1, [])


def test_an_unlogged_run_allocates_what_its_episodes_use_not_the_horizon() -> None:
    # 10^7 steps of horizon, but the formation reaches the goal in about 30 s (3000 steps); without
    # obstacles nothing else is tabulated over the horizon. A log for the horizon would be 10^6 rows
    # x 4 robots x 8 floats = 256 MB.
    s = load_scenario(
        "thesis-numerical",
        ["sim.dt=0.01", "sim.t_max=100000", "world.obstacles=[]", "success.stall_time=1000"],
    )
    run_batch(load_scenario("thesis-numerical", ["sim.dt=0.01", "sim.t_max=1", "world.obstacles=[]"]), 2,
              log_episodes=())
    tracemalloc.start()  # after a warm-up run: the imports and the kernel's cache load are not counted
    try:
        batch = run_batch(s, episodes=2, log_episodes=())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert all(r.success and r.end_time < 100 for r in batch.results)
    assert peak < 2e6, peak
