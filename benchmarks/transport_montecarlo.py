"""Delivery of a plate through randomized circle fields (issue 19's targets, docs/transport.md).

Each batch is one seeded random circle field (``world.random_obstacles.seed`` = the batch index
plus ``--first-field``), drawn like ``dense``'s (14 circles of radius 0.2–0.4 m in x = 2..14,
y = -4..4, 1.8 m apart); the batch's episodes differ in their start noise (SD 3 cm). Formations,
with ``dense-plate``'s gains, planner and plate rules:

- ``square``: ``dense-plate``'s 0.8 m square under a 1 m × 1 m × 2 cm plate of 5 kg, μ 0.5;
- ``hexagon``: six robots on a hexagon of circumradius 0.8 m (ring + three diameters) under a
  1.8 m × 1.6 m × 2 cm plate of 8 kg, μ 0.5 (every centre 0.1 m inside the plate's edge).

Four arms on the same worlds and seeds: ``plate`` (the payload on a path ``planning.margin`` 0.3 m
farther from the circles, as ``dense-plate`` shipped before the filter's edge bound),
``plate-tight`` (the payload on ``dense``'s plan, margin 0, as ``dense-plate`` ships now), ``bare``
(the same scenario as ``plate`` without the payload) and ``dense`` (no payload, ``dense``'s own planning
margin 0: how one would run the team without a plate). Prints one JSON line
per arm: episodes, delivered (success and not dropped) with its Wilson 95 % interval, drops and
their causes, failures, median time to goal. Field seeds 0..99 are for trying things; the
acceptance runs in docs/transport.md use fields from 4000 on (``--first-field 4000``), never used
to choose a setting. A seed whose 14 circles do not fit is skipped (the JSON lists the fields run).

    PYTHONPATH=src python benchmarks/transport_montecarlo.py square --fields 10 -n 100 [--backend mujoco]
        [--set payload.hold_formation=false]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from typing import Any

from omniform.config.errors import ScenarioError
from omniform.config.loader import _builtin_text, apply_override, parse_yaml, scenario_from_dict
from omniform.metrics.stats import wilson_interval
from omniform.simulation.engine import run_batch

ARMS = ("plate", "plate-tight", "bare", "dense")


def _formation(kind: str) -> tuple[list[list[float]], list[list[int]], dict[str, Any]]:
    """(positions, edges, payload section) of a formation."""
    if kind == "square":
        pos = [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]]
        edges = [[0, 1], [1, 2], [2, 3], [3, 0]]
        return pos, edges, {"size": [1.0, 1.0, 0.02], "mass": 5.0, "friction": 0.5}
    if kind == "hexagon":
        r = 0.8
        angles = [k * math.pi / 3 for k in range(6)]
        pos = [[round(r * math.cos(a), 6), round(r * math.sin(a), 6)] for a in angles]
        edges = [[k, (k + 1) % 6] for k in range(6)] + [[0, 3], [1, 4], [2, 5]]
        return pos, edges, {"size": [1.8, 1.6, 0.02], "mass": 8.0, "friction": 0.5}
    raise SystemExit(f"unknown formation {kind!r}: square | hexagon")


def scenario(kind: str, field: int, arm: str, backend: str, sets: list[str] | None = None) -> Any:
    """The scenario of one batch: formation ``kind`` through random field ``field``, arm ``arm``,
    then the ``--set`` overrides (those under ``payload.`` only on the arms with a payload)."""
    data = parse_yaml(_builtin_text("dense-plate"), "dense-plate")
    pos, edges, payload = _formation(kind)
    data["name"] = f"transport-mc-{kind}-{field}-{arm}"
    data["robots"]["start"] = pos
    data["formation"] = {"positions": pos, "edges": edges}
    data["world"]["random_obstacles"]["seed"] = field
    data["backend"] = backend
    if arm.startswith("plate"):
        data["payload"] = payload
    else:
        data.pop("payload", None)
    tight = arm in ("dense", "plate-tight")
    data["planning"] = {"enabled": True} if tight else {"enabled": True, "margin": 0.3}
    for raw in sets or []:
        if arm.startswith("plate") or not raw.startswith("payload."):
            apply_override(data, raw)
    return scenario_from_dict(data)


def _fields(kind: str, first: int, count: int) -> list[int]:
    """The first ``count`` field seeds from ``first`` on whose 14 circles fit (a seed whose draw
    cannot place them all is skipped, as a user would draw another world)."""
    out: list[int] = []
    f = first
    while len(out) < count:
        try:
            scenario(kind, f, "plate", "batch")
            out.append(f)
        except ScenarioError as err:
            if "random_obstacles" not in str(err):
                raise
        f += 1
    return out


def _arm_summary(kind: str, arm: str, res: list[tuple[int, Any]]) -> dict[str, Any]:
    n = len(res)
    dropped = [r for _, r in res if r.extras.get("payload_dropped")]
    delivered = sum(r.success and not r.extras.get("payload_dropped", False) for _, r in res)
    lo, hi = wilson_interval(delivered, n)
    times = [r.time_to_goal for _, r in res if r.time_to_goal is not None]
    offsets = [r.extras["payload_max_offset"] for _, r in res if "payload_max_offset" in r.extras]
    causes: dict[str, int] = {}
    for r in dropped:
        c = str(r.extras.get("payload_drop_cause"))
        causes[c] = causes.get(c, 0) + 1
    kinds = sorted({r.failure for _, r in res} - {None})
    lost = [(f, r.episode) for f, r in res if not r.success or r.extras.get("payload_dropped")]
    return {
        "formation": kind, "arm": arm, "episodes": n,
        "delivered": delivered, "delivered_interval": [round(lo, 4), round(hi, 4)],
        "dropped": len(dropped), "drop_causes": causes,
        "failures": {k: sum(r.failure == k for _, r in res) for k in kinds},
        "median_time_to_goal": round(statistics.median(times), 3) if times else None,
        "max_payload_offset": round(max(offsets), 4) if offsets else None,
        "not_delivered": lost[:10],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("formation", help="square | hexagon")
    ap.add_argument("--fields", type=int, default=10)
    ap.add_argument("--first-field", type=int, default=0)
    ap.add_argument("-n", "--episodes", type=int, default=100, help="episodes per field")
    ap.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    ap.add_argument("--backend", default="batch", help="batch (the 2D engines) | mujoco")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    a = ap.parse_args(argv)
    fields = _fields(a.formation, a.first_field, a.fields)
    for arm in a.arms:
        res: list[tuple[int, Any]] = []
        for f in fields:
            s = scenario(a.formation, f, arm, a.backend, a.set)
            out = run_batch(s, episodes=a.episodes, seed=f * 1000, log_episodes=())
            res += [(f, r) for r in out.results]
        print(json.dumps({**_arm_summary(a.formation, arm, res), "fields": fields}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
