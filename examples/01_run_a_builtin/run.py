"""Run a built-in scenario from Python: 200 Monte-Carlo episodes of the thesis' numerical example
with scattered starts (start noise SD 1 m) at 10 ms steps, and print the success rate with its
Wilson interval.

    .venv/bin/python examples/01_run_a_builtin/run.py
"""

from omniform.config import load_scenario
from omniform.metrics.stats import wilson_interval
from omniform.simulation.engine import run_batch

# 10 ms steps instead of the thesis' 1 ms: ten times faster, and the success rate here is the same
scenario = load_scenario("thesis-numerical", ["robots.start_noise_sd=1", "sim.dt=0.01"])
batch = run_batch(scenario, episodes=200, seed=0)
ok = sum(r.success for r in batch.results)
lo, hi = wilson_interval(ok, len(batch.results))
n = len(batch.results)
interval = f"{100 * lo:.1f}-{100 * hi:.1f} % at 95 %"
print(f"{scenario.name}: {ok}/{n} succeeded ({interval}) in {batch.wall_time_s:.2f} s")
assert ok >= 190, "the default controller should succeed almost always here"
