"""The ``sweep``, ``report`` and ``tune`` subcommands of the ``omniform`` command line.

:func:`add_subcommands` registers them on the main parser's subparsers. This module can also run
on its own (``python -m omniform.experiments.sweep_cli sweep ...``) with the same error handling.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from omniform.cli.main import progress_options, show_progress

log = logging.getLogger("omniform")

DEFAULT_STORE = "results.db"


def _warn(scenarios: list[Any]) -> None:
    """Log the scenario warnings (``config.checks``) of a sweep's cells once each, with how many
    cells they concern."""
    from collections import Counter

    from omniform.config.checks import scenario_warnings

    counts: Counter[tuple[str, str]] = Counter(w for s in scenarios for w in scenario_warnings(s))
    for (path, msg), k in counts.items():
        where = f" (in {k} of {len(scenarios)} cells)" if len(scenarios) > 1 else ""
        log.warning("warning: %s: %s%s", path, msg, where)


def _print_list() -> int:
    from omniform.experiments.sweep import list_builtin_sweeps

    items = list_builtin_sweeps()
    width = max((len(n) for n, _ in items), default=0)
    for name, desc in items:
        print(f"{name:<{width}}  {desc}")
    return 0


def _print_dry_run(sweep: Any) -> int:
    cells, episodes = len(sweep.cells), sweep.spec.episodes
    print(f"sweep {sweep.name}: {cells} cells x {episodes} episodes, {sweep.n_chunks} chunks")
    for c in sweep.cells:
        print(
            f"  cell {c.index:>3}  {c.label}  seeds {c.seed_base}..{c.seed_base + c.episodes - 1}  "
            f"hash {c.scenario_hash[:12]}"
        )
    return 0


def _open_store(path: str) -> Any:
    """The results store ``--store`` names, open for writing (its problems name the option)."""
    from omniform.experiments.store import ResultStore, StoreError

    try:
        return ResultStore(path, "a")
    except StoreError as err:
        raise ValueError(f"--store {path}: {err.reason}") from None


def _print_resume(args: argparse.Namespace, progress: Any) -> None:
    """After Ctrl-C: what is stored, and the command that resumes the sweep."""
    again = ["omniform", "sweep", args.sweep, "--store", args.store]
    if args.workers is not None:
        again += ["--workers", str(args.workers)]
    if args.scheduler:
        again += ["--scheduler", args.scheduler]
    print(
        f"interrupted: {progress.stored}/{progress.total} episodes stored in {args.store}; "
        f"resume with: {shlex.join(again)}",
        file=sys.stderr,
    )


def _cmd_sweep(args: argparse.Namespace) -> int:
    from omniform.experiments.sweep import load_sweep
    from omniform.experiments.sweep_run import SweepInterruptedError, default_workers, run_sweep

    if args.list:
        return _print_list()
    if not args.sweep:
        raise ValueError("a sweep (built-in name or YAML file) is required; see `omniform sweep --list`")
    if args.workers is not None and args.workers < 1:
        raise ValueError("--workers must be at least 1")
    sweep = load_sweep(args.sweep)
    _warn([c.scenario for c in sweep.cells])
    if args.dry_run:
        return _print_dry_run(sweep)
    from tqdm import tqdm

    from omniform.experiments.store import StoreError

    show = show_progress(args)
    workers = args.workers if args.workers is not None else default_workers()
    where = (
        f"scheduler {args.scheduler}" if args.scheduler else f"{workers} worker{'s' if workers != 1 else ''}"
    )
    bars: list[Any] = []

    def on_start(todo: int, have: int) -> None:
        log.info(
            "sweep %s: %d cells, %d episodes (%d stored, %d to run) on %s",
            sweep.name,
            len(sweep.cells),
            sweep.total_episodes,
            have,
            todo,
            where,
        )
        bars.append(
            tqdm(
                total=sweep.total_episodes,
                initial=have,
                desc=sweep.name,
                unit="ep",
                file=sys.stderr,
                disable=not show,
                smoothing=0.1,
            )
        )

    t0 = time.perf_counter()
    with _open_store(args.store) as store:
        try:
            state = run_sweep(
                sweep,
                store,
                workers=workers,
                scheduler=args.scheduler,
                progress=lambda n: bars[0].update(n),
                on_start=on_start,
            )
        except SweepInterruptedError as stop:
            if bars:
                bars[0].close()
            _print_resume(args, stop.progress)
            return 130
        except StoreError as err:  # the store failed while the sweep wrote into it
            raise ValueError(f"--store {args.store}: {err.reason}") from None
        finally:
            if bars:
                bars[0].close()
    wall = time.perf_counter() - t0
    print(
        f"sweep {sweep.name}: {len(sweep.cells)} cells, {state.stored}/{state.total} episodes "
        f"in {args.store} "
        f"({state.computed} run now in {wall:.1f} s)"
    )
    print(f"tables: omniform report {shlex.quote(args.store)}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from omniform.experiments.report import write_report

    store_path = Path(args.store)
    out = Path(args.out) if args.out else store_path.with_name(store_path.stem + "_report")
    text, paths = write_report(store_path, out, sweeps=args.sweep or None, plots=not args.no_plots)
    print(text)
    for p in paths:
        log.info("wrote %s", p)
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from omniform.config import load_scenario
    from omniform.experiments.tune import format_result, parse_param, tune

    params = [parse_param(p) for p in args.param] if args.param else None
    _warn([load_scenario(args.scenario, args.set or ())])
    result = tune(
        args.scenario,
        trials=args.trials,
        episodes=args.episodes,
        seed=args.seed,
        params=params,
        overrides=args.set or (),
        storage=args.storage,
        study_name=args.study,
        validate=args.validate,
        progress=show_progress(args),
    )
    print(format_result(result))
    return 0


def add_subcommands(sub: Any) -> None:
    """Register ``sweep``, ``report`` and ``tune`` on an argparse ``_SubParsersAction``."""
    p = sub.add_parser("sweep", help="run a parameter sweep into a results store (resumable)")
    p.add_argument("sweep", nargs="?", help="a built-in sweep name (see --list) or a sweep YAML file")
    p.add_argument("--store", default=DEFAULT_STORE, help=f"SQLite results store (default {DEFAULT_STORE})")
    p.add_argument(
        "--workers",
        "-j",
        type=int,
        metavar="K",
        help="local worker processes (default min(2, cpu count); 1 runs inline)",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the chunks on this Dask scheduler")
    p.add_argument("--list", action="store_true", help="list the built-in sweeps")
    p.add_argument("--dry-run", action="store_true", help="validate, print the cells and exit")
    progress_options(p)
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("report", help="tables (markdown, CSV) and heatmaps of the sweeps in a results store")
    p.add_argument("store", help="SQLite results store written by `omniform sweep`")
    p.add_argument("--out", help="output directory (default: STORE's name + _report, beside it)")
    p.add_argument("--sweep", action="append", metavar="NAME", help="only this sweep (repeatable)")
    p.add_argument("--no-plots", action="store_true", help="no heatmap PNGs")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser(
        "tune", help="search controller gains with Optuna (TPE) for success, then formation RMSE"
    )
    p.add_argument("scenario", help="a built-in scenario name or a YAML file")
    p.add_argument(
        "--trials",
        "-t",
        type=int,
        required=True,
        help="total trials of the study (resumed studies count theirs)",
    )
    p.add_argument("--episodes", "-n", type=int, default=100, help="episodes per trial (default 100)")
    p.add_argument(
        "--seed", type=int, default=0, help="base seed of the episodes and of the sampler (default 0)"
    )
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME=LO:HI[:log]",
        help="a gain (c_f, c_p, c_i, c_d, c_alpha, c_zeta) or dotted scenario key to search "
        "(repeatable; default c_f, c_p, c_i, c_alpha, c_zeta)",
    )
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    p.add_argument("--storage", help="Optuna storage URL, e.g. sqlite:///tune.db (makes the study resumable)")
    p.add_argument("--study", help="study name (default: derived from the scenario and the search space)")
    p.add_argument(
        "--validate",
        type=int,
        default=0,
        metavar="B",
        help="re-run the best gains on B fresh seeds after the search (default 0 = off)",
    )
    progress_options(p)
    p.set_defaults(func=_cmd_tune)


if __name__ == "__main__":
    from omniform.cli.main import main

    sys.exit(main())
