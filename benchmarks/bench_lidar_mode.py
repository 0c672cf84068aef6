"""Lidar-mode wall time against ideal sensing on the same Monte-Carlo run (issue 15's target: within 3x).

The same episodes (scenario, seeds, defaults otherwise) are run with ``sensing.mode`` ideal (the
fused kernel) and lidar (the stepped engine with the simulated scan and the perception), two ways,
alternated ``--repeat`` times so that the machine's drift hits both alike:

* the command a user runs, ``omniform run SCENARIO -n B --seed S --json -q``, each in a fresh
  process; its summary's ``wall_time_s`` (the run from the first step to the records, start-up of
  Python and the import of the package excluded; numba's cached builds are loaded in it);
* ``run_batch`` inside this process after one warm-up run of each mode (builds loaded), the
  stepping alone; with its CPU seconds (both threads of each mode counted), which a shared machine's
  load moves less than the wall time.

    PYTHONPATH=src python benchmarks/bench_lidar_mode.py --scenario exp2-two-obstacles -n 100 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch


def cli_wall(scenario: str, episodes: int, seed: int, mode: str) -> tuple[float, float]:
    """(wall_time_s, success rate) of one ``omniform run`` in a fresh process."""
    cmd = [
        sys.executable, "-m", "omniform.cli.main", "run", scenario, "-n", str(episodes), "--seed", str(seed),
        "--json", "-q", "--set", f"sensing.mode={mode}",
    ]  # fmt: skip
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=os.environ.copy())
    d = json.loads(out.stdout)
    return float(d["wall_time_s"]), float(d["success_rate"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="exp2-two-obstacles")
    ap.add_argument("-n", "--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=9000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print(f"{a.scenario}, {a.episodes} episodes from seed {a.seed}, {a.repeat} alternated pairs")
    ratios = []
    for r in range(a.repeat):
        ti, si = cli_wall(a.scenario, a.episodes, a.seed, "ideal")
        tl, sl = cli_wall(a.scenario, a.episodes, a.seed, "lidar")
        ratios.append(tl / ti)
        print(f"  command, pair {r + 1}: ideal {ti:6.2f} s ({si:.0%})  lidar {tl:6.2f} s ({sl:.0%})  "
              f"ratio {tl / ti:5.2f}x")
    scen = {m: load_scenario(a.scenario, [f"sensing.mode={m}"]) for m in ("ideal", "lidar")}
    for s in scen.values():
        run_batch(s, episodes=2, seed=a.seed, log_episodes=())
    inproc, cpu = [], []
    for r in range(a.repeat):
        t, c = {}, {}
        for m, s in scen.items():
            t0, c0 = time.perf_counter(), time.process_time()
            run_batch(s, episodes=a.episodes, seed=a.seed, log_episodes=())
            t[m], c[m] = time.perf_counter() - t0, time.process_time() - c0
        inproc.append(t["lidar"] / t["ideal"])
        cpu.append(c["lidar"] / c["ideal"])
        print(f"  in-process, pair {r + 1}: ideal {t['ideal']:6.2f} s  lidar {t['lidar']:6.2f} s  "
              f"ratio {inproc[-1]:5.2f}x  (CPU {c['ideal']:5.2f} s / {c['lidar']:5.2f} s, {cpu[-1]:5.2f}x)")
    print(f"lidar / ideal: command {min(ratios):.2f}-{max(ratios):.2f}x, "
          f"in-process {min(inproc):.2f}-{max(inproc):.2f}x (target <= 3x); "
          f"CPU seconds in-process {min(cpu):.2f}-{max(cpu):.2f}x")


if __name__ == "__main__":
    main()
