"""ROS 2 agent: scan → command time with the compiled perception against the pure-numpy reference.

Two measurements, each with both perception paths in the same run (the machine is shared, so only
figures taken side by side compare):

1. **Agent core, same scans.** The ROS-free loop of ``tests/deploy``: the bridge's simulation
   (``SimCore``) drives four reference agents through the scenario; a second set of agents with the
   compiled perception gets exactly the same scans, odometry and neighbour broadcasts. Every
   ``AgentCore.on_scan`` call is timed (wall clock and the process's CPU time) for both; their
   commands must agree.
2. **Over DDS.** ``omniform ros launch`` (4 agent processes + the bridge, lockstep and real time)
   once per path (``--param perception:=fast`` / ``reference``): each agent's scan-callback →
   ``cmd_vel``-published latency (with and without the wait for the scan's odometry) and CPU time
   per scan, and the bridge's scan-published → command-received time.

Target: median ≤ 5 ms per agent node. The load average is printed with every figure.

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
from omniform.deploy.ros2.core import AgentCore, AgentSettings
from omniform.deploy.ros2.simcore import SimCore, SimSettings


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def stats(x: list[float] | np.ndarray) -> str:
    ms = np.asarray(x) * 1e3
    return f"median {np.median(ms):7.3f} ms  p95 {np.percentile(ms, 95):7.3f} ms  (n={ms.size})"


def core_loop(scenario: str, sets: list[str]) -> dict[str, dict[str, list[float]]]:
    """Per-scan wall and CPU seconds of AgentCore.on_scan for both paths on the same inputs."""
    s = load_scenario(scenario, sets)
    sim = SimCore(s, SimSettings())
    paths = ("reference", "fast")
    # a command per scan (control_rate 0): on_scan then does the scan's own work (perception and one
    # control step) and advance() the rest of the period after it; with the node's 50 Hz ticks the
    # scan callback does the same plus a step or two of catch-up
    agents = {
        p: [AgentCore(s, AgentSettings(robot=i, perception=p, control_rate=0.0)) for i in range(sim.n)]
        for p in paths
    }
    for p in paths:
        agents[p][0].warm_up()
    out: dict[str, dict[str, list[float]]] = {p: {"wall": [], "cpu": []} for p in paths}
    nxt = 0.0
    while not sim.done:
        t = sim.t
        for p in paths:
            for i, a in enumerate(agents[p]):
                a.on_odom(sim.p[i, 0], sim.p[i, 1], sim.yaw[i], t, *sim.v[i], 0.0)
        if t >= nxt - 1e-9:
            nxt += sim.settings.lidar.period
            r = sim.scan()
            for i in range(sim.n):
                u = {}
                for p in paths:
                    w0, c0 = time.perf_counter(), time.process_time()
                    u[p] = agents[p][i].on_scan(r[i], t)
                    out[p]["cpu"].append(time.process_time() - c0)
                    out[p]["wall"].append(time.perf_counter() - w0)
                    agents[p][i].advance()
                if not np.allclose(u["fast"], u["reference"], atol=1e-9, rtol=0):
                    raise SystemExit(f"the paths disagree at t = {t:.2f} s, robot {i}: {u}")
                sim.set_command(i, u["reference"][0], u["reference"][1], 0.0)
            for i in range(sim.n):
                for j in agents["reference"][i].neighbours:
                    ref_j = agents["reference"][j]
                    for p in paths:
                        agents[p][i].on_neighbour_zeta(j, *ref_j.zeta, t, ref_j.halt_level(t))
        sim.step()
    return out


def launch(scenario: str, sets: list[str], perception: str, rate: float, domain: int) -> dict[str, Any]:
    cmd = [
        sys.executable, "-m", "omniform.cli.main", "ros", "launch", scenario, "--json", "--rate", str(rate),
        "--domain-id", str(domain), "--param", f"perception:={perception}",
        *[a for kv in sets for a in ("--set", kv)],
    ]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if out.returncode != 0:
        raise SystemExit(f"launch with {perception} failed:\n{out.stderr[-3000:]}")
    d: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return d


def over_dds(scenario: str, sets: list[str], rate: float) -> None:
    """Both perception paths through ``omniform ros launch`` at one bridge rate."""
    mode = "lockstep" if rate == 0 else f"rate {rate:g}"
    print(f"\n2. omniform ros launch {scenario} ({mode}, 4 agents + bridge)")
    med: dict[str, dict[str, float]] = {}
    for k, p in enumerate(("reference", "fast")):
        before = load()
        d = launch(scenario, sets, p, rate, 30 + (os.getpid() * 5 + k + int(10 * rate)) % 60)
        r = d["results"][0]
        agents = d["agents"]
        bridge = d["ros"]["scan_to_cmd_ms"]

        def col(key: str, q: str, agents: list[dict[str, Any]] = agents) -> list[float]:
            return [float(a[key][q]) for a in agents]

        med[p] = {
            "latency": float(np.median(col("latency_ms", "median"))),
            "compute": float(np.median(col("compute_ms", "median"))),
            "cpu": float(np.median(col("cpu_ms", "median"))),
            "bridge": float(bridge["median"]),
        }
        print(
            f"  {p}: {'success' if r['success'] else r['failure']}, real-time factor "
            f"{d['ros']['real_time_factor']}  ({before} before, {load()} after)"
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
        print(
            f"    bridge: scan published -> cmd_vel arrived: median {bridge['median']}, p95 {bridge['p95']}"
        )
    for key in ("latency", "compute", "cpu", "bridge"):
        print(
            f"  speed-up fast / reference, {key} (median of the agents' medians): "
            f"{med['reference'][key] / med['fast'][key]:.1f}x"
        )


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
    print(f"\n1. AgentCore.on_scan, {args.scenario}, same scans for both paths ({load()})")
    res = core_loop(args.scenario, args.set)
    for p in ("reference", "fast"):
        print(f"  {p:9s} wall {stats(res[p]['wall'])}   cpu {stats(res[p]['cpu'])}")
    for k in ("wall", "cpu"):
        ratio = np.median(res["reference"][k]) / np.median(res["fast"][k])
        print(f"  speed-up fast / reference ({k}, medians): {ratio:.1f}x")
    print(f"  ({load()})")
    if args.no_ros:
        return
    for rate in (float(x) for x in args.rates.split(",")):
        over_dds(args.scenario, args.set, rate)


if __name__ == "__main__":
    main()
