"""The ``compare`` subcommand of the ``omniform`` command line (see :mod:`omniform.experiments.compare`)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from omniform.cli.main import progress_options, show_progress

log = logging.getLogger("omniform")

#: the scenarios of thesis Table 5.3 (experiments 1–4 of §5.2)
TABLE_5_3_SCENARIOS = ("exp1-square", "exp2-two-obstacles", "exp3-corridor", "exp4-narrow-corridor")


def _cmd_compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from omniform.experiments.compare import APPROACHES, run_compare

    sources = list(args.scenarios)
    if args.thesis_table_5_3:
        sources += [s for s in TABLE_5_3_SCENARIOS if s not in sources]
    if not sources:
        raise ValueError("give at least one scenario (built-in name or YAML file), or --thesis-table-5-3")
    approaches = tuple(a.strip() for a in args.approaches.split(",")) if args.approaches else APPROACHES
    show = show_progress(args)
    total = args.episodes * len(sources) * len(approaches)
    with tqdm(total=total, desc="compare", unit="ep", file=sys.stderr, disable=not show) as bar:
        text, comparisons, paths = run_compare(
            sources,
            args.episodes,
            args.seed,
            Path(args.out) if args.out else None,
            args.set or (),
            approaches,
            progress=bar.update,
        )
    for comp in comparisons:
        for ap, r in comp.results.items():
            if r.error:
                print(f"warning: {comp.name}: {ap} {r.error}", file=sys.stderr)
    for p in paths:
        log.info("wrote %s", p)
    sys.stdout.write(text)
    return 0


def add_subcommand(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``omniform compare`` on the main parser's subparsers."""
    p = sub.add_parser(
        "compare",
        help="run the reactive controller and the DWA on the same seeds and compare them",
        description="Both approaches on the same seeds per scenario: a markdown table (success with "
        "Wilson interval, time to goal, formation RMSE, minimum clearance, compute per robot-step), "
        "which approach is better and why, and with --out the thesis Figs. 5.2-5.5 4-panel figures.",
    )
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="built-in scenario names or YAML files")
    p.add_argument("--episodes", "-n", type=int, default=100, help="episodes per approach (default 100)")
    p.add_argument("--seed", type=int, default=0, help="base seed S; episode b uses seed S+b (default 0)")
    p.add_argument("--out", help="directory for compare.md, compare.json and the figures")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a key of every scenario, e.g. --set sim.t_max=60 (repeatable)",
    )
    p.add_argument(
        "--approaches", metavar="A,B", help="comma-separated subset of reactive,dwa (default both)"
    )
    p.add_argument(
        "--thesis-table-5-3",
        action="store_true",
        help="add the thesis' experiments 1-4 (exp1-square ... exp4-narrow-corridor): Table 5.3 next to "
        "the thesis values",
    )
    progress_options(p)
    p.set_defaults(func=_cmd_compare)
