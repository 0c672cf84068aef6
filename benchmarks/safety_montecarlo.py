"""Collisions of the safety filter in randomized worlds (issue 13, docs/safety.md).

Each batch is one seeded random circle field (``world.random_obstacles.seed`` = the batch index
plus ``--first-field``) with two discs walking across the path at up to ``--walker`` × the robots'
speed, drawn from the same seed; the batch's episodes differ in their start noise. Formations:
``square`` (4 robots, 1.5 m), ``hexagon`` (6, circumradius 1.5 m), ``grid`` (100 robots, 10 × 10 at
0.8 m, through a few posts).

    PYTHONPATH=src python benchmarks/safety_montecarlo.py square --fields 20 -n 50 [--sensing lidar] [--off]

prints one JSON line: episodes, collisions (and with what), success, median time to goal, least
clearances and the filter's summary keys. Fields 0..99 were used to tune the filter's defaults;
the acceptance runs in docs/safety.md use fields from 1000 on (``--first-field 1000``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from typing import Any

import numpy as np

from omniform.config.loader import apply_override, scenario_from_dict
from omniform.simulation.engine import run_batch

SPEED = 0.7  # actuator.max_speed (m/s), the default


def _formation(kind: str) -> tuple[list[list[float]], list[list[int]], float]:
    """(positions, edges, goal x) of a formation."""
    if kind == "square":
        pos = [[0.0, 0.0], [0.0, 1.5], [-1.5, 0.0], [-1.5, 1.5]]
        return pos, [[0, 1], [0, 2], [1, 3], [2, 3]], 16.0
    if kind == "hexagon":
        pos = [[1.5 * math.cos(k * math.pi / 3), 1.5 * math.sin(k * math.pi / 3)] for k in range(6)]
        edges = [[k, (k + 1) % 6] for k in range(6)] + [[0, 3], [1, 4], [2, 5]]
        return pos, edges, 16.0
    if kind == "grid":
        pos = [[0.8 * (k % 10), 0.8 * (k // 10)] for k in range(100)]
        edges = [[k, k + 1] for k in range(100) if k % 10 != 9] + [[k, k + 10] for k in range(90)]
        return pos, edges, 24.0
    raise SystemExit(f"unknown formation {kind!r}: square | hexagon | grid")


def scenario(
    kind: str, field: int, sensing: str, walker: float, off: bool, sets: list[str] | None = None
) -> Any:
    """The scenario of one batch: formation ``kind`` through random field ``field``, then the
    ``--set`` overrides."""
    pos, edges, goal_x = _formation(kind)
    p = np.asarray(pos)
    start = (p - p.mean(axis=0)).round(6).tolist()
    rng = np.random.default_rng(10_000 + field)
    grid = kind == "grid"
    walkers = []
    for k in range(2):
        side = 1.0 if k == 0 else -1.0
        x = float(rng.uniform(5.0, goal_x - 5.0))
        v = float(rng.uniform(0.3, 1.0)) * walker * SPEED
        y0 = side * (12.0 if grid else 7.0)
        walkers.append(
            {"circle": {"center": [x, y0], "radius": 0.3}, "motion": {"velocity": [0.0, -side * v]}}
        )
    data = {
        "name": f"safety-mc-{kind}-{field}",
        "robots": {"start": start, "radius": 0.15, "start_noise_sd": 0.3 if grid else 0.5},
        "formation": {"positions": start, "edges": edges},
        "goal": {"position": [goal_x, 0.0]},
        "world": {
            "obstacles": walkers,
            "random_obstacles": {
                "count": 6 if grid else 14, "radius": [0.2, 0.5],
                "area": [[4.0, -6.0 if grid else -4.0], [goal_x - 4.0, 6.0 if grid else 4.0]],
                "seed": field, "min_gap": 1.2, "clear_of_start_and_goal": 1.5,
            },
        },
        "sensing": {"mode": sensing},
        "controller": {"safety": {"enabled": not off}},
        "sim": {"t_max": 150.0 if grid else 90.0},
    }
    for raw in sets or []:
        apply_override(data, raw)
    return scenario_from_dict(data)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("formation")
    ap.add_argument("--fields", type=int, default=10)
    ap.add_argument("--first-field", type=int, default=0)
    ap.add_argument("-n", "--episodes", type=int, default=20)
    ap.add_argument("--sensing", default="ideal")
    ap.add_argument("--walker", type=float, default=0.5, help="walkers' top speed / robots' speed")
    ap.add_argument("--off", action="store_true", help="filter off (controller.safety.enabled=false)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    a = ap.parse_args(argv)
    res = []
    for f in range(a.first_field, a.first_field + a.fields):
        s = scenario(a.formation, f, a.sensing, a.walker, a.off, a.set)
        res += [(f, r) for r in run_batch(s, episodes=a.episodes, seed=f * 1000, log_episodes=()).results]
    coll = [(f, r.episode, r.failure_position) for f, r in res if r.failure == "collision"]
    times = [r.time_to_goal for _, r in res if r.time_to_goal is not None]
    clear = [r.min_obstacle_clearance for _, r in res if r.min_obstacle_clearance is not None]
    hmin = [r.extras["min_barrier"] for _, r in res if r.extras.get("min_barrier") is not None]
    act = [r.extras["safety_activity"] for _, r in res if "safety_activity" in r.extras]
    out = {
        "formation": a.formation, "sensing": a.sensing, "filter": not a.off,
        "fields": [a.first_field, a.first_field + a.fields - 1],
        "episodes": len(res), "collisions": len(coll), "collided": coll[:10],
        "failures": {k: sum(r.failure == k for _, r in res) for k in {r.failure for _, r in res} if k},
        "success": sum(r.success for _, r in res) / len(res),
        "median_time_to_goal": statistics.median(times) if times else None,
        "min_obstacle_clearance": min(clear) if clear else None,
        "min_robot_separation": min(r.min_robot_separation for _, r in res),
        "min_barrier": min(hmin) if hmin else None,
        "mean_safety_activity": statistics.fmean(act) if act else None,
        "braking_steps": sum(int(r.extras.get("safety_braking", 0)) for _, r in res),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
