"""ROS 2 agent: scan → command time of the agent (compiled perception + control step), and the bridge.

Two measurements:

1. **Agent core, without ROS.** The ROS-free loop of ``tests/deploy``: the bridge's simulation
   (``BridgeSim``, the episode stepper) drives four agents through the scenario, a command per scan
   (``control_rate`` 0: ``on_scan`` then does the scan's own work, perception and one control step).
   Every ``AgentCore.on_scan`` call is timed (wall clock and the process's CPU time), and so is every
   step of the bridge's simulation (``BridgeSim.observe`` + ``act``: scan cast, plant, scorer).
2. **Over DDS.** ``omniform ros launch`` (4 agent processes + the bridge) at each bridge rate: each
   agent's scan-callback → ``cmd_vel``-published latency (with and without the wait for the scan's
   odometry) and CPU time per scan, and the bridge's scan-published → command-received time.

The baseline is the target, measured figures print as a share of it: median ≤ 5 ms per scan and
agent node; the bridge must step faster than real time (one ``sim.dt`` of wall time per step). The
load average is printed with every figure: the machine is shared.

Usage: python benchmarks/bench_ros_latency.py [--scenario wall-gap] [--set K=V] [--rates 0,1] [--no-ros]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import numba
import numpy as np

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.core import AgentCore

TARGET_S = 0.005  # per scan and agent


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def stats(x: list[float] | np.ndarray) -> str:
    ms = np.asarray(x) * 1e3
    return f"median {np.median(ms):7.3f} ms  p95 {np.percentile(ms, 95):7.3f} ms  (n={ms.size})"


def core_loop(scenario: str, sets: list[str]) -> dict[str, list[float]]:
    """Per-scan wall and CPU seconds of AgentCore.on_scan, and wall seconds per bridge step."""
    s = load_scenario(scenario, sets)
    sim = BridgeSim(s)
    agents = [AgentCore(s, AgentSettings(robot=i, control_rate=0.0)) for i in range(sim.n)]
    agents[0].warm_up()
    out: dict[str, list[float]] = {"wall": [], "cpu": [], "bridge": []}
    while not sim.done:
        t = sim.t
        w0 = time.perf_counter()
        scanned = sim.observe()
        w_obs = time.perf_counter() - w0
        p, v, yaw, _ = sim.odometry()
        for i, a in enumerate(agents):
            a.on_odom(p[i, 0], p[i, 1], yaw[i], t, *v[i], 0.0)  # heading 0: world = body frame
        if scanned:
            for i, a in enumerate(agents):
                w0, c0 = time.perf_counter(), time.process_time()
                u = a.on_scan(sim.scans.ranges[i], t)
                out["cpu"].append(time.process_time() - c0)
                out["wall"].append(time.perf_counter() - w0)
                a.advance()
                sim.set_command(i, u[0], u[1], 0.0)
            for a in agents:
                for j in a.neighbours:
                    a.on_neighbour_zeta(j, *agents[j].zeta, t, agents[j].halt_level(t))
        w0 = time.perf_counter()
        sim.act()
        out["bridge"].append(w_obs + time.perf_counter() - w0)
    print(f"  run: {sim.status} at t = {sim.t:.2f} s")
    return out


def launch(scenario: str, sets: list[str], rate: float, domain: int) -> dict[str, Any]:
    cmd = [
        sys.executable, "-m", "omniform.cli.main", "ros", "launch", scenario, "--json", "--rate", str(rate),
        "--domain-id", str(domain), *[a for kv in sets for a in ("--set", kv)],
    ]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if out.returncode != 0:
        raise SystemExit(f"launch at rate {rate:g} failed:\n{out.stderr[-3000:]}")
    d: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return d


def over_dds(scenario: str, sets: list[str], rate: float) -> None:
    """``omniform ros launch`` at one bridge rate."""
    mode = "lockstep" if rate == 0 else f"rate {rate:g}"
    print(f"\n2. omniform ros launch {scenario} ({mode}, 4 agents + bridge)")
    before = load()
    d = launch(scenario, sets, rate, 30 + (os.getpid() * 5 + int(10 * rate)) % 60)
    r = d["results"][0]
    agents = d["agents"]
    bridge = d["ros"]["scan_to_cmd_ms"]

    def col(key: str, q: str) -> list[float]:
        return [float(a[key][q]) for a in agents]

    print(
        f"  {'success' if r['success'] else r['failure']}, formation rmse {r['formation_rmse']}, real-time "
        f"factor {d['ros']['real_time_factor']}  ({before} before, {load()} after)"
    )
    for key, name in (
        ("latency_ms", "latency, scan callback -> cmd_vel published"),
        ("compute_ms", "  the same less the wait for odometry"),
        ("cpu_ms", "CPU time per scan"),
    ):
        med_s = ", ".join(f"{v:.2f}" for v in col(key, "median"))
        p95_s = ", ".join(f"{v:.2f}" for v in col(key, "p95"))
        print(f"    {name:45s} median [{med_s}] ms, p95 [{p95_s}] ms")
    waited = [a["counts"]["waited_for_odom"] / max(a["counts"]["scans"], 1) for a in agents]
    print(f"    scans that waited for their odometry: {', '.join(f'{100 * w:.0f} %' for w in waited)}")
    print(f"    bridge: scan published -> cmd_vel arrived: median {bridge['median']}, p95 {bridge['p95']}")
    lag = d["ros"].get("odom_lag_ms")
    if lag:  # paced runs only: how far behind the wall-clock schedule each odometry tick went out
        print(
            f"    bridge: odometry tick behind schedule: median {lag['median']}, p99 {lag['p99']}, "
            f"max {lag['max']} ms; {lag['late_ticks']} of {lag['ticks']} ticks later than one period "
            f"(target: median < one {1e3 / 50:.0f} ms period)"
        )
    share = np.median(col("compute_ms", "median")) / (TARGET_S * 1e3)
    print(f"  compute per scan (median of the agents' medians) / the 5 ms target: {share:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="wall-gap")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    ap.add_argument("--rates", default="0,1", help="bridge rates to launch at (0 = lockstep; default 0,1)")
    ap.add_argument("--no-ros", action="store_true", help="only the ROS-free agent-core measurement")
    args = ap.parse_args()
    print(
        f"machine: {platform.machine()}  cpus={os.cpu_count()} numba_threads={numba.get_num_threads()} "
        f"python={platform.python_version()} numpy={np.__version__}"
    )
    print(f"\n1. AgentCore.on_scan and BridgeSim steps, {args.scenario} ({load()})")
    res = core_loop(args.scenario, args.set)
    print(f"  on_scan     wall {stats(res['wall'])}   cpu {stats(res['cpu'])}")
    print(f"  bridge step wall {stats(res['bridge'])}")
    dt = float(load_scenario(args.scenario, args.set).sim.dt)
    print(f"  on_scan CPU (median) / the 5 ms target: {np.median(res['cpu']) / TARGET_S:.3f}")
    print(f"  bridge step (median) / sim.dt (real time): {np.median(res['bridge']) / dt:.3f}")
    print(f"  ({load()})")
    if args.no_ros:
        return
    for rate in (float(x) for x in args.rates.split(",")):
        over_dds(args.scenario, args.set, rate)


if __name__ == "__main__":
    main()
