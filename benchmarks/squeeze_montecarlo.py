"""Formations that squeeze through randomized gates (issue 14's "formations that squeeze through",
docs/scenarios.md "Formations that squeeze through").

Each world is one seeded draw (``--first-world`` + index): a wall across the way at x = 6 with one
gate, 12 m of wall on either side of it; a formation drawn from line (4–6 robots), wedge (5),
v (5), grid (3 × 3), hexagon (polygon of 6) and circle (8), spacing 1–1.6 m, 0.2 m bodies,
``knn(3)`` graph (``rigid`` for the grid); the gate's width uniform between what the squeezed
formation needs (its least half-width at σ_min, body and ``controller.safe_distance`` both sides,
plus 5 cm) and the designed formation's width less 0.2 m (so the disc footprint never fits),
drawn again until that range is not empty; its centre 0–1 m off the straight line; the goal at
(14, 0). Every episode of a world differs in its start noise (SD 5 cm).

Two arms on the same worlds and seeds: ``squeeze`` (the defaults: ``planning.squeeze`` true) and
``around`` (``planning.squeeze=false``: the footprint's own plan round the wall). Prints one JSON
line per arm: episodes, success with its Wilson 95 % interval, failures, the worlds where the
planner chose the squeeze, and median time to goal. Worlds 0..99 are for trying things; the
acceptance runs in docs/scenarios.md use worlds from 5000 on (``--first-world 5000``), never used to
choose a setting.

    PYTHONPATH=src python benchmarks/squeeze_montecarlo.py --worlds 40 -n 5 [--set sensing.mode=lidar]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from typing import Any

import numpy as np

from omniform.config.loader import apply_override, scenario_from_dict
from omniform.metrics.stats import wilson_interval
from omniform.planning.squeeze import smallest_scale
from omniform.simulation.engine import run_batch

SHAPES = (
    ("line", 4), ("line", 5), ("line", 6), ("wedge", 5), ("v", 5), ("grid", 9), ("polygon", 6), ("circle", 8)
)
ARMS = ("squeeze", "around")
RADIUS = 0.2


def _half_widths(pos: np.ndarray) -> tuple[float, float]:
    """(least, largest) half-width of the points over every direction (m)."""
    ang = np.radians(np.arange(0.0, 180.0, 2.0))
    proj = np.abs(pos @ np.stack([np.cos(ang), np.sin(ang)], axis=1).T).max(axis=0)
    return float(proj.min()), float(np.hypot(pos[:, 0], pos[:, 1]).max())


def world(index: int) -> dict[str, Any]:
    """The scenario dict of world ``index`` (module docstring)."""
    rng = np.random.default_rng(index)
    while True:  # a formation and spacing for which some gate blocks the disc but admits the squeeze
        shape, n = SHAPES[int(rng.integers(len(SHAPES)))]
        spacing = round(float(rng.uniform(1.0, 1.6)), 2)
        form: dict[str, Any] = {"type": shape, "n": n, "spacing": spacing}
        if shape == "polygon":
            form["sides"] = 6
        data: dict[str, Any] = {
            "name": f"squeeze-mc-{index}",
            "robots": {"start_centroid": [0, 0], "radius": RADIUS, "start_noise_sd": 0.05},
            "formation": {"shape": form, "graph": "rigid" if shape == "grid" else "knn(3)"},
            "goal": {"position": [14, 0]},
            "sim": {"t_max": 150},
        }
        probe = scenario_from_dict(data)
        pos = np.asarray(probe.formation.positions, dtype=float)
        pos = pos - pos.mean(axis=0)
        sigma = smallest_scale(probe, pos)
        least, outer = _half_widths(pos)
        lo = 2.0 * (sigma * least + RADIUS + float(probe.controller.safe_distance)) + 0.05
        hi = 2.0 * (outer + RADIUS) - 0.2
        if lo < hi:
            break
    width = float(rng.uniform(lo, hi))
    y0 = float(rng.uniform(-1.0, 1.0))
    top, bottom = y0 + width / 2, y0 - width / 2
    data["world"] = {"obstacles": [
        {"segment": {"from": [6, top], "to": [6, top + 12]}},
        {"segment": {"from": [6, bottom], "to": [6, bottom - 12]}},
    ]}  # fmt: skip
    data["description"] = f"{shape} of {n} at {spacing} m, gate {width:.2f} m wide centred at y = {y0:.2f}"
    return data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, default=40)
    ap.add_argument("--first-world", type=int, default=0)
    ap.add_argument("-n", "--episodes", type=int, default=5)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    for arm in ARMS:
        ok = 0
        total = 0
        failures: dict[str, int] = {}
        times: list[float] = []
        squeezed: list[int] = []
        for w in range(args.first_world, args.first_world + args.worlds):
            sets = list(args.set) + (["planning.squeeze=false"] if arm == "around" else [])
            data = world(w)
            for raw in sets:
                apply_override(data, raw)
            s = scenario_from_dict(data)
            r = run_batch(s, episodes=args.episodes, seed=1000 * w, log_episodes=())
            if r.planning.get("reason") == "squeeze":
                squeezed.append(w)
            for e in r.results:
                total += 1
                if e.success:
                    ok += 1
                    times.append(float(e.time_to_goal))
                else:
                    failures[str(e.failure)] = failures.get(str(e.failure), 0) + 1
        lo, hi = wilson_interval(ok, total)
        print(json.dumps({
            "arm": arm, "set": args.set, "worlds": [args.first_world, args.first_world + args.worlds - 1],
            "episodes": total, "success": ok, "rate": round(ok / max(total, 1), 4),
            "wilson95": [round(lo, 4), round(hi, 4)], "failures": failures,
            "squeezed_worlds": len(squeezed),
            "median_time_to_goal": round(statistics.median(times), 2) if times else math.nan,
        }), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
