"""``omniform compare``: the reactive controller and the DWA on the same seeds, scenario by scenario.

For every scenario both approaches run the same episodes (seeds ``S .. S+B-1``, so the same start
draws and the same random worlds: common random numbers). The result is a markdown table of
success with its Wilson 95 % interval, time to goal, formation RMSE, minimum clearance and compute
time per robot-step, with a verdict per scenario that says which approach is better and why, and
per scenario and approach the 4-panel figure of thesis Figs. 5.2–5.5 of episode 0.

The thesis' Table 5.3 (RMSE and SD over time of the error of each robot's distance to robot 0, in
experiments 1–4) is printed next to the measured values for every scenario that has thesis values
(:data:`THESIS_TABLE_5_3`); ``omniform compare --thesis-table-5-3`` runs exactly exp1–exp4.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from omniform.config import Scenario, load_scenario
from omniform.metrics.stats import wilson_interval
from omniform.simulation.engine import BatchResult, run_batch

__all__ = [
    "APPROACHES",
    "THESIS_TABLE_5_3",
    "ApproachResult",
    "ScenarioComparison",
    "compare_scenario",
    "markdown_report",
    "run_compare",
    "verdict",
]

#: The two approaches of the thesis: eq. 3.2 (reactive) and eq. 3.14 (formation term + DWA).
APPROACHES = ("reactive", "dwa")

#: Thesis Table 5.3: per experiment, (RMSE, SD) in m of |‖p_j − p_0‖ − ‖p*_j − p*_0‖| for robots
#: j = 1, 2, 3 (the thesis' agents 2, 3, 4 relative to agent 1).
THESIS_TABLE_5_3: dict[str, list[tuple[float, float]]] = {
    "exp1-square": [(0.0138, 0.0062), (0.0190, 0.0097), (0.0111, 0.0079)],
    "exp2-two-obstacles": [(0.0138, 0.0064), (0.0195, 0.0097), (0.0109, 0.0081)],
    "exp3-corridor": [(0.0480, 0.0365), (0.0653, 0.0476), (0.0520, 0.0336)],
    "exp4-narrow-corridor": [(0.0412, 0.0292), (0.0331, 0.0233), (0.0270, 0.0200)],
}


@dataclass
class ApproachResult:
    """One approach on one scenario: its batch, or why it could not run."""

    approach: str
    scenario: Scenario | None
    batch: BatchResult | None = None
    error: str | None = None

    @property
    def available(self) -> bool:
        return self.batch is not None

    @property
    def n(self) -> int:
        return len(self.batch.results) if self.batch is not None else 0

    @property
    def successes(self) -> int:
        return sum(r.success for r in self.batch.results) if self.batch is not None else 0

    @property
    def interval(self) -> tuple[float, float]:
        """Wilson 95 % interval of the success rate."""
        return wilson_interval(self.successes, self.n)

    def _median(self, values: Sequence[float | None]) -> float | None:
        vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
        return float(np.median(vals)) if vals else None

    @property
    def time_to_goal(self) -> float | None:
        """Median time to goal over the successful episodes (s)."""
        return self._median([r.time_to_goal for r in self.batch.results] if self.batch else [])

    @property
    def formation_rmse(self) -> float | None:
        """Median over episodes of the formation error RMSE (m)."""
        return self._median([r.formation_rmse for r in self.batch.results] if self.batch else [])

    def _present(self, name: str) -> list[Any]:
        """The episodes' values of result field ``name`` that are not None (none without a batch)."""
        if self.batch is None:
            return []
        return [v for v in (getattr(r, name) for r in self.batch.results) if v is not None]

    @property
    def min_clearance(self) -> float | None:
        """Smallest body-to-obstacle clearance over all episodes (m); None without obstacles."""
        vals = self._present("min_obstacle_clearance")
        return float(min(vals)) if vals else None

    @property
    def max_path_deviation(self) -> float | None:
        """Largest distance of the centroid from the goal polyline over all episodes (m); None for a
        point goal."""
        vals = self._present("max_path_deviation")
        return float(max(vals)) if vals else None

    @property
    def waypoints_missed(self) -> int | None:
        """Intermediate waypoints missed, summed over the episodes; None for a point goal."""
        vals = self._present("waypoints_missed")
        return int(sum(vals)) if vals else None

    @property
    def ms_per_robot_step(self) -> float | None:
        """Wall time per simulated robot-step in ms (batch wall time / Σ_b steps_b / N).

        Episodes run batched, so this is the amortized cost of one robot's control step including
        sensing and scoring, the quantity to compare between the approaches on one machine.
        """
        if self.batch is None or self.scenario is None:
            return None
        dt = float(self.scenario.sim.dt)
        steps = sum(max(1, round(r.end_time / dt)) for r in self.batch.results)
        return 1000.0 * self.batch.wall_time_s / (steps * self.scenario.n_robots)

    @property
    def failures(self) -> Counter[str]:
        if self.batch is None:
            return Counter()
        return Counter(str(r.failure) for r in self.batch.results if not r.success)

    def distance_table(self) -> list[tuple[float, float]]:
        """Table 5.3 form: per robot j ≥ 1, (RMSE, SD) of the distance error to robot 0 (episode mean)."""
        if self.batch is None or not self.batch.results:
            return []
        rmse = np.mean([r.distance_rmse_to_robot0 for r in self.batch.results], axis=0)
        sd = np.mean([r.distance_sd_to_robot0 for r in self.batch.results], axis=0)
        return [(float(a), float(b)) for a, b in zip(rmse, sd, strict=True)]


@dataclass
class ScenarioComparison:
    """Both approaches on one scenario, and which is better."""

    name: str
    results: dict[str, ApproachResult]
    better: str | None = None
    reason: str = ""
    figures: list[Path] = field(default_factory=list)


def _run_one(
    source: str,
    approach: str,
    overrides: Sequence[str],
    episodes: int,
    seed: int,
    progress: Callable[[int], None] | None,
) -> ApproachResult:
    scenario = load_scenario(source, [*overrides, f"controller.type={approach}"])
    try:
        # a short warm-up run first, so that compiling kernels is not counted as compute time
        warm = load_scenario(
            source, [*overrides, f"controller.type={approach}", f"sim.t_max={10 * scenario.sim.dt}"]
        )
        run_batch(warm, episodes=1, seed=seed, log_episodes=())
        batch = run_batch(scenario, episodes=episodes, seed=seed, log_episodes=(0,), progress=progress)
    except (ValueError, NotImplementedError, KeyError) as exc:
        # an approach this version cannot run is reported in the table, the other one still runs
        return ApproachResult(approach, scenario, None, f"not available: {exc}")
    return ApproachResult(approach, scenario, batch)


def _fmt(x: float | None, spec: str, unit: str = "") -> str:
    return "–" if x is None else f"{x:{spec}}{unit}"


def _fmt_us(ms: float | None) -> str:
    """A compute time given in ms, printed in µs with 3 significant digits (the kernel needs < 1 µs)."""
    return "–" if ms is None else f"{1000.0 * ms:.3g} µs"


def verdict(a: ApproachResult, b: ApproachResult) -> tuple[str | None, str]:
    """Which of two approaches is better on one scenario, and why.

    Success comes first: if the Wilson intervals of the two success rates are disjoint, the higher
    rate wins. Otherwise the success rates are statistically indistinguishable and the approach
    that is better on more of formation RMSE (lower), time to goal (lower) and minimum clearance
    (higher) wins; formation RMSE breaks a tie, since keeping the shape is the task.

    Returns:
        ``(name or None, reason)``; None when neither can be called better.
    """
    if not a.available or not b.available:
        if not a.available and not b.available:
            return None, "neither approach could run"
        ok, bad = (a, b) if a.available else (b, a)
        return ok.approach, f"{bad.approach} {bad.error}"
    if a.successes == 0 and b.successes == 0:
        return None, f"neither succeeds (0/{a.n} and 0/{b.n}); failures: " + "; ".join(
            f"{r.approach} " + ", ".join(f"{c} {m}" for c, m in r.failures.most_common()) for r in (a, b)
        )
    (alo, ahi), (blo, bhi) = a.interval, b.interval
    rate = f"{a.approach} {a.successes}/{a.n}, {b.approach} {b.successes}/{b.n}"
    if alo > bhi or blo > ahi:
        win, lose = (a, b) if alo > bhi else (b, a)
        why = ", ".join(f"{c} {m}" for c, m in lose.failures.most_common())
        return (
            win.approach,
            f"higher success ({rate}; Wilson intervals disjoint); {lose.approach} fails by {why}",
        )
    metrics = [
        ("lower", "formation RMSE", a.formation_rmse, b.formation_rmse, -1, ".4f", " m"),
        ("shorter", "time to goal", a.time_to_goal, b.time_to_goal, -1, ".1f", " s"),
        ("larger", "min clearance", a.min_clearance, b.min_clearance, +1, ".3f", " m"),
    ]
    score = {a.approach: 0, b.approach: 0}
    wins: dict[str, list[str]] = {a.approach: [], b.approach: []}
    for word, label, va, vb, sign, spec, unit in metrics:
        if va is None or vb is None or va == vb:
            continue
        w = a.approach if (va - vb) * sign > 0 else b.approach
        score[w] += 1
        wins[w].append(f"{word} {label} ({va:{spec}} vs {vb:{spec}}{unit})")
    if score[a.approach] == score[b.approach]:
        ra, rb = a.formation_rmse or 0.0, b.formation_rmse or 0.0
        best = a.approach if ra <= rb else b.approach
    else:
        best = max(score, key=lambda k: score[k])
    other = b.approach if best == a.approach else a.approach
    text = f"same success within the Wilson intervals ({rate})"
    if wins[best]:
        text += "; " + ", ".join(wins[best])
    if wins[other]:
        text += f"; {other} has " + ", ".join(wins[other])
    return best, text


def compare_scenario(
    source: str,
    episodes: int,
    seed: int,
    overrides: Sequence[str] = (),
    approaches: Sequence[str] = APPROACHES,
    progress: Callable[[int], None] | None = None,
) -> ScenarioComparison:
    """Run ``approaches`` on one scenario (built-in name or YAML path) with the same seeds."""
    results = {ap: _run_one(source, ap, overrides, episodes, seed, progress) for ap in approaches}
    first = next(r.scenario for r in results.values() if r.scenario is not None)
    assert first is not None
    comp = ScenarioComparison(str(first.name), results)
    if len(approaches) == 2:
        comp.better, comp.reason = verdict(results[approaches[0]], results[approaches[1]])
    return comp


def _success_cell(r: ApproachResult) -> str:
    if not r.available:
        return "not available"
    lo, hi = r.interval
    return f"{r.successes}/{r.n} = {100 * r.successes / r.n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _failure_cell(r: ApproachResult) -> str:
    if not r.available:
        return str(r.error)
    return ", ".join(f"{c} {m}" for c, m in r.failures.most_common()) or "–"


def markdown_report(comparisons: Sequence[ScenarioComparison], episodes: int, seed: int) -> str:
    """The comparison table, the verdicts, and Table 5.3 where the thesis has values."""
    lines = [
        f"Episodes per approach and scenario: {episodes}, seeds {seed}..{seed + episodes - 1} (the same for "
        "both approaches). Success with Wilson 95 % interval; time to goal is the median over successful "
        "episodes; formation RMSE the median over episodes; min clearance the smallest over all episodes; "
        "path deviation the largest distance of the centroid from the goal polyline over all episodes, "
        "waypoints missed the intermediate waypoints never reached, summed over episodes (– for a point "
        "goal); compute is wall time per simulated robot-step (batched).",
        "",
        "| scenario | approach | success | time to goal | formation RMSE | min clearance "
        "| path deviation | waypoints missed | compute / robot-step | failures |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for comp in comparisons:
        for ap, r in comp.results.items():
            mark = " **(better)**" if ap == comp.better else ""
            lines.append(
                f"| {comp.name} | {ap}{mark} | {_success_cell(r)} | {_fmt(r.time_to_goal, '.1f', ' s')} "
                f"| {_fmt(r.formation_rmse, '.4f', ' m')} | {_fmt(r.min_clearance, '.3f', ' m')} "
                f"| {_fmt(r.max_path_deviation, '.3f', ' m')} | {_fmt(r.waypoints_missed, 'd')} "
                f"| {_fmt_us(r.ms_per_robot_step)} | {_failure_cell(r)} |"
            )
    judged = [comp for comp in comparisons if len(comp.results) >= 2]
    if judged:  # one approach alone has nothing to be compared with
        lines += ["", "Verdicts:", ""]
    for comp in judged:
        who = comp.better if comp.better is not None else "neither"
        lines.append(f"- **{comp.name}**: {who} — {comp.reason}")
    table = table_5_3(comparisons)
    if table:
        lines += ["", table]
    return "\n".join(lines) + "\n"


def table_5_3(comparisons: Sequence[ScenarioComparison]) -> str:
    """Thesis Table 5.3 form for the scenarios with thesis values: RMSE and SD (m) of the distance
    error to robot 0 per robot, measured (mean over episodes) next to the thesis."""
    rows = [c for c in comparisons if c.name in THESIS_TABLE_5_3]
    if not rows:
        return ""
    lines = [
        "Table 5.3 form: RMSE / SD over time (m) of |‖p_j − p_0‖ − ‖p*_j − p*_0‖|, mean over episodes "
        "(robots from 0; the thesis' agents 2, 3, 4 are robots 1, 2, 3).",
        "",
        "| experiment | robot | thesis RMSE / SD | "
        + " | ".join(f"{ap} RMSE / SD" for ap in rows[0].results)
        + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in rows[0].results) + " |",
    ]
    for comp in rows:
        tables = {ap: r.distance_table() for ap, r in comp.results.items()}
        for j, (t_rmse, t_sd) in enumerate(THESIS_TABLE_5_3[comp.name], start=1):
            cells = []
            for ap in comp.results:
                tab = tables[ap]
                if len(tab) >= j:
                    rmse, sd = tab[j - 1]
                    ok = "" if rmse <= t_rmse else " (above)"
                    cells.append(f"{rmse:.4f} / {sd:.4f}{ok}")
                else:
                    cells.append("–")
            lines.append(f"| {comp.name} | {j} | {t_rmse:.4f} / {t_sd:.4f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary_json(comparisons: Sequence[ScenarioComparison], episodes: int, seed: int) -> dict[str, Any]:
    """Every number of the report as one JSON-ready object."""
    out: dict[str, Any] = {"episodes": episodes, "seed": seed, "scenarios": []}
    for comp in comparisons:
        entry: dict[str, Any] = {"scenario": comp.name, "better": comp.better, "reason": comp.reason}
        for ap, r in comp.results.items():
            lo, hi = r.interval
            entry[ap] = {
                "available": r.available,
                "error": r.error,
                "successes": r.successes,
                "episodes": r.n,
                "success_interval": [round(lo, 4), round(hi, 4)],
                "time_to_goal_median": r.time_to_goal,
                "formation_rmse_median": r.formation_rmse,
                "min_clearance": r.min_clearance,
                "max_path_deviation": r.max_path_deviation,
                "waypoints_missed": r.waypoints_missed,
                "ms_per_robot_step": r.ms_per_robot_step,
                "failures": dict(r.failures),
                "distance_rmse_sd_to_robot0": r.distance_table(),
            }
        out["scenarios"].append(entry)
    return out


def write_figures(comp: ScenarioComparison, out: Path) -> list[Path]:
    """Per approach, the thesis Figs. 5.2–5.5 4-panel figure of episode 0 (with the planner's path)."""
    from omniform.experiments.outputs import scene_from_scenario
    from omniform.viz.figures import plot_distance_errors

    paths = []
    for ap, r in comp.results.items():
        if r.batch is None or r.scenario is None or 0 not in r.batch.trajectories:
            continue
        traj = r.batch.trajectories[0]
        scene = scene_from_scenario(r.scenario)
        planned = getattr(traj, "planned_path", None)
        paths.append(plot_distance_errors(scene, traj, out / f"{comp.name}_{ap}.png", planned_path=planned))
    return paths


def run_compare(
    sources: Sequence[str],
    episodes: int,
    seed: int,
    out: Path | None = None,
    overrides: Sequence[str] = (),
    approaches: Sequence[str] = APPROACHES,
    progress: Callable[[int], None] | None = None,
) -> tuple[str, list[ScenarioComparison], list[Path]]:
    """Compare ``approaches`` on every scenario; with ``out``, write compare.md, compare.json and figures.

    Returns:
        ``(markdown, comparisons, paths written)``.
    """
    if episodes < 1:
        raise ValueError("--episodes must be at least 1")
    if seed < 0:
        raise ValueError("--seed must be non-negative")
    unknown = [a for a in approaches if a not in APPROACHES]
    if unknown or not approaches:
        what = repr(unknown[0]) if unknown else "(none given)"
        raise ValueError(f"--approaches: unknown approach {what}; choose from {', '.join(APPROACHES)}")
    for src in sources:  # every scenario is validated before anything runs
        load_scenario(src, overrides)
    comparisons = [compare_scenario(s, episodes, seed, overrides, approaches, progress) for s in sources]
    text = markdown_report(comparisons, episodes, seed)
    paths: list[Path] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for comp in comparisons:
            comp.figures = write_figures(comp, out)
            paths += comp.figures
        md = out / "compare.md"
        md.write_text(text, encoding="utf-8")
        js = out / "compare.json"
        js.write_text(
            json.dumps(summary_json(comparisons, episodes, seed), indent=2) + "\n", encoding="utf-8"
        )
        paths += [md, js]
    return text, comparisons, paths
