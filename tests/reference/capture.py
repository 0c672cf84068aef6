"""Run every reference case and store its trajectories: ``python tests/reference/capture.py``.

Run once at the commit the references pin (561e51e); the files in ``data/`` are the record.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.reference.cases import CASES, SEED, Case

DATA = Path(__file__).resolve().parent / "data"


def run_case(case: Case) -> dict[str, np.ndarray]:
    """The arrays that pin a case: positions, commands and ζ of every episode, and its results."""
    from omniform.config import load_scenario
    from omniform.simulation.engine import run_batch

    s = load_scenario(case.scenario, list(case.overrides))
    eps = tuple(range(case.episodes))
    r = run_batch(s, episodes=case.episodes, seed=SEED, log_episodes=eps, engine=case.engine)
    out: dict[str, np.ndarray] = {}
    for e in eps:
        tr = r.trajectories[e]
        out[f"positions_{e}"] = tr.positions
        out[f"commands_{e}"] = tr.commands
        out[f"zeta_{e}"] = tr.zeta
    keys = ("success", "failure", "time_to_goal", "min_obstacle_clearance", "min_robot_separation",
            "formation_rmse", "max_formation_error", "final_formation_error", "end_time")
    res = [{k: getattr(x, k) for k in keys} for x in r.results]
    out["results"] = np.array(json.dumps(res))
    return out


def main() -> None:
    DATA.mkdir(exist_ok=True)
    only = set(sys.argv[1:])
    for case in CASES:
        if only and case.name not in only:
            continue
        arrays = run_case(case)
        np.savez_compressed(DATA / f"{case.name}.npz", **arrays)
        print(case.name, json.loads(str(arrays["results"]))[0]["failure"], flush=True)


if __name__ == "__main__":
    main()
