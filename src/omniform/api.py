"""The Python API: load a scenario, run its Monte-Carlo batch, or step its episodes yourself.

``omniform.run`` is what ``omniform run`` does (the CLI calls it): the same engines, the same
per-episode records, the same SPEC §4 summary. ``omniform.make_setup`` gives the arrays an
:class:`~omniform.simulation.stepper.EpisodeStepper` (or a learning environment) steps.

    import omniform
    result = omniform.run("exp2-two-obstacles", episodes=20, seed=0)
    result.success_rate, result.episodes[0].time_to_goal, result.summary["success_interval"]

See ``docs/api.md``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from omniform.config import Scenario, load_scenario
from omniform.core.types import Compiled, Setup
from omniform.simulation.engine import BatchResult, EpisodeResult, run_batch
from omniform.simulation.trajectory import Trajectory

log = logging.getLogger("omniform")

#: Share of (scan, robot, neighbour) samples a lidar run must match for its figures to be the
#: lidar's; below it the neighbour estimates mostly came from the start prior and the odometry.
MIN_MATCHED_SHARE = 0.25


@dataclass
class RunResult:
    """One run of a scenario's episodes.

    Attributes:
        scenario: the validated scenario that ran (overrides applied).
        batch: the engine's result (per-episode records, logged trajectories, gains, wall time).
        summary: the SPEC §4 JSON object ``omniform run --json`` prints (with ``warnings`` when any).
        scenario_warnings: the scenario's warnings (``config.checks``), one line each.
        run_warnings: what the run found (:func:`scan_warnings`), one line each.
    """

    scenario: Scenario
    batch: BatchResult
    summary: dict[str, Any]
    scenario_warnings: list[str] = field(default_factory=list)
    run_warnings: list[str] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """The scenario's and the run's warnings, as in ``summary["warnings"]``."""
        return self.scenario_warnings + self.run_warnings

    @property
    def episodes(self) -> list[EpisodeResult]:
        """One record per episode, in episode order."""
        return self.batch.results

    @property
    def success_rate(self) -> float:
        """Share of the episodes that succeeded (0..1)."""
        return self.batch.success_rate

    @property
    def trajectories(self) -> dict[int, Trajectory]:
        """The logged episodes' trajectories, by episode index."""
        return self.batch.trajectories


def as_scenario(scenario: Scenario | str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """A validated scenario from a :class:`Scenario`, a built-in name or a YAML path, with
    ``--set`` style overrides (``"controller.gains.c_f=8"``) applied."""
    if isinstance(scenario, Scenario):
        if not overrides:
            return scenario
        from omniform.config import scenario_from_dict

        return scenario_from_dict(scenario.model_dump(mode="json"), str(scenario.name), overrides)
    return load_scenario(scenario, overrides)


def run(
    scenario: Scenario | str | Path,
    episodes: int | None = None,
    seed: int | None = None,
    *,
    overrides: Sequence[str] = (),
    log_episodes: Sequence[int] = (),
    progress: Callable[[int], None] | None = None,
    engine: str = "auto",
    on_step: Callable[[Any], None] | None = None,
) -> RunResult:
    """Run a scenario's Monte-Carlo batch (what ``omniform run`` does).

    Args:
        scenario: a :class:`Scenario`, a built-in name (``omniform scenarios``) or a YAML path.
        episodes: number of episodes B (default ``sim.episodes``).
        seed: base seed S (default ``sim.seed``); episode b uses seed S + b.
        overrides: ``"key=value"`` overrides, as ``--set``.
        log_episodes: episode indices whose trajectories are logged (``result.trajectories``).
        progress: called with the number of episodes that finished since the last call.
        engine: ``"auto"``, ``"kernel"`` or ``"stepper"`` (``simulation.engine.run_batch``).
        on_step: called with the :class:`~omniform.simulation.stepper.EpisodeStepper` at the start
            and after every step, e.g. ``omniform.viz.live.LiveView.on_step``; runs the stepped engine.

    Returns:
        A :class:`RunResult`; its scenario warnings were also logged (logger ``omniform``).

    Raises:
        ScenarioError: the scenario or an override is invalid (one path-named line per problem).
        ValueError: a bad episode count, seed or engine name.
    """
    from omniform.config.checks import scenario_warnings
    from omniform.config.limits import MAX_EPISODES, MAX_SEED
    from omniform.experiments.summary import summary_dict

    check_count("episodes", episodes, 1, MAX_EPISODES)
    check_count("seed", seed, 0, MAX_SEED)
    s = as_scenario(scenario, overrides)
    warnings = [f"{p}: {m}" if p else m for p, m in scenario_warnings(s)]
    for line in warnings:
        log.warning("warning: %s", line)
    batch = run_batch(
        s, episodes=episodes, seed=seed, log_episodes=log_episodes, progress=progress, engine=engine,
        on_step=on_step,
    )  # fmt: skip
    found = scan_warnings(batch)
    summary = summary_dict(batch)
    if warnings or found:
        summary["warnings"] = warnings + found
    return RunResult(s, batch, summary, warnings, found)


def make_setup(
    scenario: Scenario | str | Path,
    episodes: int = 1,
    seed: int | None = None,
    compiled: Compiled | None = None,
) -> Setup:
    """What an :class:`~omniform.simulation.stepper.EpisodeStepper` steps: the scenario compiled,
    and B = ``episodes`` starts drawn for seeds S .. S+B−1 (S = ``seed``, default ``sim.seed``),
    exactly as ``run`` draws them. ``compiled``: the scenario's arrays when already compiled
    (``simulation.compile.compile_scenario``), to draw new starts only.

    Raises:
        UnreachableGoalError: the planner finds no path for the formation (a ``ValueError``).
    """
    from omniform.config.limits import MAX_EPISODES, MAX_SEED
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.starts import draw_starts, episode_seed

    check_count("episodes", episodes, 1, MAX_EPISODES)
    check_count("seed", seed, 0, MAX_SEED)
    s = as_scenario(scenario)
    c = compiled if compiled is not None else compile_scenario(s)
    base = int(seed if seed is not None else s.sim.seed)
    seeds = [episode_seed(base, b) for b in range(episodes)]
    starts, _ = draw_starts(
        c.start, float(s.robots.start_noise_sd), float(s.robots.radius), c.world, c.offsets[0], seeds,
        int(s.robots.max_start_redraws),
    )  # fmt: skip
    return Setup(s, c, np.ascontiguousarray(starts), seeds)


def check_count(option: str, value: int | None, low: int, high: int) -> None:
    """Refuse a whole-number option outside ``[low, high]`` (``None``: not given)."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{option} must be a whole number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{option} must be between {low} and {high:.3g}, got {value}")


def scan_warnings(batch: Any) -> list[str]:
    """A lidar run whose scans rarely matched a graph neighbour (a neighbour not valid, or a false
    estimate): its neighbour estimates came from the start prior and the broadcast odometry, so its
    figures say little about the lidar. Empty for other sensing modes."""
    samples = sum(int(r.extras.get("neighbour_samples") or 0) for r in batch.results)
    if not samples:
        return []
    missed = sum(int(r.extras.get("missed_neighbours") or 0) for r in batch.results)
    false = sum(int(r.extras.get("false_neighbours") or 0) for r in batch.results)
    matched = samples - missed - false
    if matched >= MIN_MATCHED_SHARE * samples:
        return []
    return [
        f"sensing.lidar: scans matched only {100 * matched / samples:.0f} % of the neighbour samples "
        f"({missed} missed, {false} false of {samples}); the neighbour estimates came mostly from the "
        "start prior and the broadcast odometry, not from the lidar (check beams, noise_sd_rel, max_range)"
    ]
