"""The JSON run summary of SPEC §4 and the human-readable table."""

from __future__ import annotations

from collections import Counter
from typing import Any

from omniform.metrics.stats import wilson_interval
from omniform.simulation.engine import BatchResult

RESULT_KEYS = (
    "episode",
    "seed",
    "success",
    "failure",
    "time_to_goal",
    "min_obstacle_clearance",
    "min_robot_separation",
    "formation_rmse",
    "max_formation_error",
    "final_formation_error",
    "distance_rmse_to_robot0",
    "path_length",
)


def _round(x: Any, nd: int = 4) -> Any:
    if isinstance(x, float):
        return round(x, nd)
    if isinstance(x, list):
        return [_round(v, nd) for v in x]
    return x


def summary_dict(batch: BatchResult) -> dict[str, Any]:
    """The SPEC §4 object: the contract keys, plus ``success_interval`` (Wilson 95 %) and, per
    episode, where and when a failure happened."""
    n = len(batch.results)
    k = sum(r.success for r in batch.results)
    lo, hi = wilson_interval(k, n)
    results = []
    for r in batch.results:
        d = {key: _round(getattr(r, key)) for key in RESULT_KEYS}
        d["failure_time"] = None if r.success else round(r.end_time, 3)
        d["failure_position"] = _round(r.failure_position)
        results.append(d)
    return {
        "scenario": batch.scenario,
        "controller": batch.controller,
        "episodes": n,
        "success_rate": round(k / n, 6) if n else 0.0,
        "success_interval": [round(lo, 4), round(hi, 4)],
        "wall_time_s": round(batch.wall_time_s, 3),
        "results": results,
    }


def summary_table(batch: BatchResult) -> str:
    """A short plain-text summary for the terminal."""
    rs = batch.results
    n = len(rs)
    k = sum(r.success for r in rs)
    lo, hi = wilson_interval(k, n)
    causes = Counter(r.failure for r in rs if not r.success)
    lines = [
        f"scenario   {batch.scenario}  ({batch.controller}, {n} episode{'s' if n != 1 else ''}, "
        f"{batch.wall_time_s:.2f} s)",
        f"success    {k}/{n} = {100 * k / max(n, 1):.1f} %  (95 % CI {100 * lo:.1f}–{100 * hi:.1f} %)",
    ]
    if causes:
        lines.append("failures   " + ", ".join(f"{c}: {m}" for c, m in causes.most_common()))
    if n <= 10:
        lines.append("")
        lines.append(
            f"{'ep':>3} {'seed':>6} {'result':>10} {'t_goal s':>9} {'clear m':>8} {'sep m':>7} "
            f"{'e_f rmse':>9} {'e_f final':>9}"
        )
        for r in rs:
            res = "success" if r.success else str(r.failure)
            tg = f"{r.time_to_goal:.1f}" if r.time_to_goal is not None else "-"
            cl = f"{r.min_obstacle_clearance:.3f}" if r.min_obstacle_clearance is not None else "-"
            lines.append(
                f"{r.episode:>3} {r.seed:>6} {res:>10} {tg:>9} {cl:>8} {r.min_robot_separation:>7.3f} "
                f"{r.formation_rmse:>9.4f} {r.final_formation_error:>9.4f}"
            )
    else:
        import numpy as np

        ok = [r for r in rs if r.success]
        if ok:
            t_goal = np.array([r.time_to_goal for r in ok], dtype=float)
            lines.append(f"t_goal     median {np.median(t_goal):.1f} s (successful episodes)")
        clear = [r.min_obstacle_clearance for r in rs if r.min_obstacle_clearance is not None]
        if clear:
            lines.append(f"clearance  min {min(clear):.3f} m, median {float(np.median(clear)):.3f} m")
        lines.append(f"e_f rmse   median {float(np.median([r.formation_rmse for r in rs])):.4f} m")
    return "\n".join(lines)
