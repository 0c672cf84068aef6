"""The JSON run summary of SPEC §4 and the human-readable table."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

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
    "max_path_deviation",
    "waypoints_missed",
)


#: failure causes a run warns about on stderr (a timeout or collision is visible in the table already;
#: a formation that gave up, or has no path, is what a user must be told about and where)
WARN_FAILURES = ("stalled", "unreachable")
#: episodes reported one line each; the others are summarised in one line
WARN_LINES = 5


def _round(x: Any, nd: int = 4) -> Any:
    if isinstance(x, float):
        return round(x, nd)
    if isinstance(x, list):
        return [_round(v, nd) for v in x]
    return x


def summary_dict(batch: BatchResult) -> dict[str, Any]:
    """The SPEC §4 object: the contract keys, plus ``success_interval`` (Wilson 95 %), ``gains``
    (the gains the robots used, ``control.gains.gains_used``: ``c_f`` per robot after the
    sampled-data bound), ``planning`` (whether the global planner engaged and why,
    ``planning.engage``) and, per episode, where and when a failure happened."""
    n = len(batch.results)
    k = sum(r.success for r in batch.results)
    lo, hi = wilson_interval(k, n)
    results = []
    for r in batch.results:
        d = {key: _round(getattr(r, key)) for key in RESULT_KEYS}
        d["failure_time"] = None if r.failure_time is None else round(r.failure_time, 3)
        d["failure_position"] = _round(r.failure_position)
        # per-episode additions of the engine's parts (e.g. perception quality in lidar sensing)
        d.update({key: _round(v) for key, v in r.extras.items()})
        results.append(d)
    out = {
        "scenario": batch.scenario,
        "controller": batch.controller,
        "episodes": n,
        "success_rate": round(k / n, 6) if n else 0.0,
        "success_interval": [round(lo, 4), round(hi, 4)],
        "wall_time_s": round(batch.wall_time_s, 3),
        "gains": batch.gains,
        "planning": batch.planning,
        "results": results,
    }
    out.update(delivery_rates(batch))
    return out


def delivery_rates(batch: BatchResult) -> dict[str, Any]:
    """With a payload: ``delivered_rate`` (episodes that succeeded without dropping it), its Wilson
    95 % ``delivered_interval`` and ``payload_drop_rate``; {} without a payload."""
    rs = [r for r in batch.results if "payload_dropped" in r.extras]
    if not rs:
        return {}
    n = len(rs)
    k = sum(r.success and not r.extras["payload_dropped"] for r in rs)
    lo, hi = wilson_interval(k, n)
    drops = sum(bool(r.extras["payload_dropped"]) for r in rs)
    return {
        "delivered_rate": round(k / n, 6),
        "delivered_interval": [round(lo, 4), round(hi, 4)],
        "payload_drop_rate": round(drops / n, 6),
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
    if batch.planning:
        lines.append(planning_line(batch.planning, n))
    rates = delivery_rates(batch)
    if rates:
        d_lo, d_hi = rates["delivered_interval"]
        lines.append(
            f"delivered  {100 * rates['delivered_rate']:.1f} %  "
            f"(95 % CI {100 * d_lo:.1f}–{100 * d_hi:.1f} %), "
            f"payload dropped in {100 * rates['payload_drop_rate']:.1f} %"
        )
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
        ok = [r for r in rs if r.success]
        if ok:
            t_goal = np.array([r.time_to_goal for r in ok], dtype=float)
            lines.append(f"t_goal     median {np.median(t_goal):.1f} s (successful episodes)")
        clear = [r.min_obstacle_clearance for r in rs if r.min_obstacle_clearance is not None]
        if clear:
            lines.append(f"clearance  min {min(clear):.3f} m, median {float(np.median(clear)):.3f} m")
        lines.append(f"e_f rmse   median {float(np.median([r.formation_rmse for r in rs])):.4f} m")
    body = body_line(batch)
    if body:
        lines.append(body)
    return "\n".join(lines)


def body_line(batch: BatchResult) -> str:
    """With a plant that detects contact physically (MuJoCo, ``body_clearance`` in the episodes'
    keys): the line that says the clearance above is then centre to boundary (docs/mujoco.md), with
    the chassis' least clearance of the run; "" otherwise. The same trajectories in ``doorway``
    showed 0.56 m there against 0.29 m in the batch engine, which scores the body disc."""
    if not any("body_clearance" in r.extras for r in batch.results):
        return ""
    body = [r.extras["body_clearance"] for r in batch.results if r.extras.get("body_clearance") is not None]
    least = f"{min(body):.3f} m" if body else "never within 1 m"  # mujoco.model.CLEARANCE_RANGE
    what = "clearance above: centre to boundary (contact checked physically)"
    return f"body       {what}; chassis' least {least}"


def planning_line(p: dict[str, Any], episodes: int | None = None) -> str:
    """The table's line on the planner, e.g. ``planning   auto: engaged (line blocked: the straight
    line comes 0.70 m from an obstacle, footprint 0.86 m)``, with a squeeze ``...; the formation
    turns 80° and scales to 1)``; with a takeover armed (``planning.takeover``) and the run's
    ``episodes``, ``...); takeover after 10 s without progress: 4 of 4 episodes``."""
    setting = {True: "true", False: "false"}.get(p["enabled"], str(p["enabled"]))
    text = f"planning   {setting}: {'engaged' if p['engaged'] else 'not engaged'} ({p['reason']}"
    if p.get("footprint") is not None:
        clear = p.get("line_clearance")
        near = "no static obstacle"
        if clear is not None:
            near = f"the straight line comes {clear:.2f} m from an obstacle"
        text += f": {near}, footprint {p['footprint']:.2f} m"
    sq = p.get("squeeze")
    if sq:  # planning.squeeze: what the formation does on the way
        text += f"; the formation turns {sq['rotation_deg']:g}° and scales to {sq['scale']:g}"
    text += ")"
    if p.get("takeover") is not None:  # the planner may take over a team that stalls on the free line
        text += f"; takeover after {p['takeover']:g} s without progress"
        if episodes is not None:
            text += f": {p.get('takeovers', 0)} of {episodes} episode{'s' if episodes != 1 else ''}"
    return text


def _when_where(t: float | None, pos: Any) -> str:
    text = f"at t = {t:.1f} s" if t is not None else "at an unknown time"
    if pos is not None and len(pos) == 2 and all(math.isfinite(float(v)) for v in pos):
        text += f" near ({float(pos[0]):.2f}, {float(pos[1]):.2f})"
    return text


def failure_warnings(batch: BatchResult, limit: int = WARN_LINES) -> list[str]:
    """Lines telling when and where episodes stalled or found no path to the goal.

    One line per episode for the first ``limit`` of them, e.g.
    ``episode 3 stalled at t = 41.2 s near (2.10, 3.40)`` (the place is the centroid when the
    failure was detected); the remaining ones are summarised in one line with their count per
    cause, time range and median place. Empty when no episode failed that way.
    """
    bad = [r for r in batch.results if r.failure in WARN_FAILURES]
    lines = [
        f"episode {r.episode} {r.failure} {_when_where(r.failure_time, r.failure_position)}"
        for r in bad[:limit]
    ]
    rest = bad[limit:]
    if rest:
        counts = Counter(str(r.failure) for r in rest)
        times = [r.failure_time for r in rest if r.failure_time is not None]
        places = [r.failure_position for r in rest if r.failure_position is not None]
        text = (
            f"... and {len(rest)} more episodes ("
            + ", ".join(f"{c}: {m}" for c, m in counts.most_common())
            + ")"
        )
        if times:
            text += f" between t = {min(times):.1f} and {max(times):.1f} s"
        if places:
            med = np.nanmedian(np.asarray(places, dtype=float), axis=0)
            if np.all(np.isfinite(med)):
                text += f", median place ({med[0]:.2f}, {med[1]:.2f})"
        lines.append(text + "; --json lists failure_time and failure_position per episode")
    return lines
