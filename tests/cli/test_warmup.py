"""``omniform warmup`` compiles every kernel family once and says so; bad input is a clear error."""

from __future__ import annotations

import subprocess
import sys

from omniform.cli.warmup import FAMILIES


def test_warmup_runs_every_family_and_leaves_them_cached() -> None:
    cmd = [sys.executable, "-m", "omniform.cli.main", "warmup", "--jobs", "2"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    assert sorted(line.split(": ", 1)[1].rsplit(" (", 1)[0] for line in lines[:-1]) == sorted(FAMILIES)
    assert lines[-1].startswith("every kernel is cached")
    # after it a new process loads the fused kernel and the stepped engine's batch step from the
    # cache: numba counts cache hits for them and no miss (a miss would be a compile)
    probe = (
        "from omniform import load_scenario\n"
        "from omniform.simulation.engine import run_batch\n"
        "from omniform.simulation.kernel import simulate_batch\n"
        "from omniform.control.reactive.batch import step_batch\n"
        "s = load_scenario('thesis-numerical', ['sim.t_max=0.2', 'sim.dt=0.01'])\n"
        "for engine in ('kernel', 'stepper'):\n"
        "    run_batch(s, episodes=2, log_episodes=(), engine=engine)\n"
        "for f in (simulate_batch, step_batch):\n"
        "    print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert [line.split() for line in out.stdout.splitlines()] == [["1", "0"], ["1", "0"]], out.stdout


def test_jobs_below_one_is_a_clear_error() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "omniform.cli.main", "warmup", "--jobs", "0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2 and "--jobs must be at least 1" in out.stderr
    assert "Traceback" not in out.stderr
