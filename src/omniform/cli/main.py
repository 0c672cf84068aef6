"""The ``omniform`` command line.

``omniform scenarios`` lists the built-in scenarios; ``omniform run SCENARIO`` runs one (a built-in
name or a YAML file) and prints a summary table, or the SPEC §4 JSON object with ``--json``.
Logs and progress go to stderr so stdout stays machine-readable.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omniform import __version__

log = logging.getLogger("omniform")


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from omniform.config import list_builtin

    items = list_builtin()
    width = max(len(n) for n, _ in items)
    for name, desc in items:
        print(f"{name:<{width}}  {desc}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from omniform.api import as_scenario, check_count, run
    from omniform.config.limits import MAX_EPISODES, MAX_SEED
    from omniform.experiments.summary import failure_warnings, summary_table

    check_count("--episodes", args.episodes, 1, MAX_EPISODES)
    check_count("--seed", args.seed, 0, MAX_SEED)
    check_count("--log-episodes", args.log_episodes, 0, MAX_EPISODES)
    scenario = as_scenario(args.scenario, args.set or ())
    view = _live_view(args, scenario)
    episodes = args.episodes if args.episodes is not None else scenario.sim.episodes
    episodes = 1 if view is not None else episodes
    show = show_progress(args)
    log_eps = tuple(range(min(episodes, args.log_episodes))) if args.out else ()
    hold = 0.0  # the live view serves on after the episode, not after an error
    try:
        with tqdm(
            total=episodes, desc=f"{scenario.name}", unit="ep", file=sys.stderr, disable=not show
        ) as bar:
            watch = view.on_step if view is not None else None
            result = run(
                scenario, episodes, args.seed, log_episodes=log_eps, progress=bar.update, on_step=watch
            )
        hold = args.live_hold
    finally:
        if view is not None:
            view.close(hold)
    batch, summary = result.batch, result.summary
    for line in failure_warnings(batch) + result.run_warnings:
        print(f"warning: {line}", file=sys.stderr)
    if args.out:
        from omniform.experiments.outputs import write_outputs

        paths = write_outputs(
            scenario, batch, summary, Path(args.out), animation=args.animation, progress=show
        )
        for p in paths:
            log.info("wrote %s", p)
    if args.json:
        print(json.dumps(summary))
    else:
        print(summary_table(batch))
        if args.out:
            print(f"outputs    {args.out}/ ({len(paths)} files)")
    return 0


def _live_view(args: argparse.Namespace, scenario: Any) -> Any:
    """The live view of ``--live`` (a started :class:`omniform.viz.live.LiveView`), or None."""
    if not args.live:
        return None
    from omniform.api import check_count
    from omniform.experiments.outputs import scene_from_scenario
    from omniform.viz.live import DEFAULT_PORT, LiveView

    if args.episodes not in (None, 1):
        raise ValueError("--live runs one episode (episode 0 of --seed): drop --episodes or give -n 1")
    port = DEFAULT_PORT if args.live_port is None else args.live_port
    check_count("--live-port", port, 0, 65535)
    for opt in ("live_speed", "live_wait", "live_hold"):
        value = getattr(args, opt)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"--{opt.replace('_', '-')} must be a number >= 0, got {value}")
    view = LiveView(
        scene_from_scenario(scenario), port=port, host=args.live_host, speed=args.live_speed,
        wait=args.live_wait,
    )  # fmt: skip
    log.info("live view: %s (in Foxglove: Open connection, Foxglove WebSocket)", view.url)
    return view


def foreign_error(exc: BaseException) -> str | None:
    """The message for an exception of another library that bad input can still cause past the
    translations at its source (which name the field); ``None`` for a bug, which keeps its traceback."""
    import sqlite3

    module = type(exc).__module__.split(".")[0]
    if isinstance(exc, MemoryError):
        return (
            "not enough memory for this run; lower --episodes (sim.episodes), sim.t_max / sim.dt or "
            "the number of logged episodes"
        )
    if isinstance(exc, RecursionError):
        return "the input is nested too deeply to be read"
    if isinstance(exc, sqlite3.Error):
        return f"SQLite failed ({exc}): check the --store / --storage file"
    if module in ("sqlalchemy", "optuna"):
        return (
            f"the Optuna storage failed ({type(exc).__name__}: {str(exc).splitlines()[0]}): check --storage"
        )
    if module == "yaml":
        return f"malformed YAML: {exc}"
    if module == "mujoco":
        return (
            f"MuJoCo failed ({type(exc).__name__}: {exc}); check the scenario's mujoco section "
            "(timestep, body_size, body_mass) and the obstacles' sizes"
        )
    return None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omniform",
        description="Distributed formation control of omni-wheeled robots with obstacle avoidance.",
    )
    parser.add_argument("--version", action="version", version=f"omniform {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging on stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("run", help="run a scenario's episodes and summarize them")
    p.add_argument("scenario", help="a built-in scenario name (see `omniform scenarios`) or a YAML file")
    p.add_argument("--episodes", "-n", type=int, help="number of episodes B (default: sim.episodes)")
    p.add_argument("--seed", type=int, help="base seed S; episode b uses seed S+b (default: sim.seed)")
    p.add_argument("--out", help="directory for summary.json, figures, animation and trajectories")
    p.add_argument("--json", action="store_true", help="print the SPEC §4 JSON summary on stdout")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set controller.gains.c_f=8 (repeatable)",
    )
    p.add_argument(
        "--log-episodes",
        type=int,
        default=1,
        metavar="K",
        help="with --out, log and plot the first K episodes (default 1)",
    )
    p.add_argument(
        "--animation", choices=("gif", "mp4"), default="gif", help="animation format (default gif)"
    )
    progress_options(p)
    _live_options(p)
    p.set_defaults(func=_cmd_run)

    from omniform.cli.warmup import add_subcommand as add_warmup
    from omniform.deploy.ros2.cli import add_subcommands as add_ros
    from omniform.experiments.compare_cli import add_subcommand as add_compare
    from omniform.experiments.sweep_cli import add_subcommands as add_sweeps

    for add in (add_sweeps, add_compare, add_ros, add_warmup):
        add(sub)
    return parser


def progress_options(p: argparse.ArgumentParser) -> None:
    """``--progress`` and ``--quiet``, which :func:`show_progress` reads."""
    p.add_argument(
        "--progress", action="store_true", help="show the progress bar even when stderr is not a terminal"
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def show_progress(args: argparse.Namespace) -> bool:
    """Whether a command shows its progress bar: with ``--progress``, or on a terminal without ``--quiet``."""
    return bool(args.progress or (not args.quiet and sys.stderr.isatty()))


def _live_options(p: argparse.ArgumentParser) -> None:
    """``--live`` and its options on ``omniform run`` (docs/live.md)."""
    g = p.add_argument_group("live view (Foxglove WebSocket, needs the foxglove-sdk package)")
    g.add_argument(
        "--live", action="store_true", help="run one episode in real time and stream it to Foxglove"
    )
    g.add_argument(
        "--live-port",
        type=int,
        help="WebSocket port (default 8765, Foxglove's; 0: any free one)",
    )
    g.add_argument("--live-host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    for opt, default, metavar, text in (
        ("--live-speed", 1.0, "X", "sim seconds per wall second (default 1; 0: no pacing)"),
        ("--live-wait", 0.0, "S", "wait up to S s for a client before starting (default 0)"),
        ("--live-hold", 0.0, "S", "keep serving S s after the episode ends (default 0)"),
    ):
        g.add_argument(opt, type=float, default=default, metavar=metavar, help=text)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (2 for bad input)."""
    from omniform.config import ScenarioError
    from omniform.simulation.starts import StartError

    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(message)s", stream=sys.stderr
    )
    logging.getLogger("matplotlib").setLevel(logging.WARNING)
    try:
        return int(args.func(args))
    except ScenarioError as exc:
        print(f"error: invalid scenario\n{exc}", file=sys.stderr)
        return 2
    except (StartError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        text = foreign_error(exc)
        if text is None:
            raise
        print(f"error: {text}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
