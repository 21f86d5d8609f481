"""``plot RUN_DIR...``: re-draw the learning curves of finished compare or train folders (no re-run)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trainers.experiments.commands.options import canonical, strategy_option

PARSER_OPTIONS: dict[str, Any] = {
    "description": "Re-draw learning curves from finished compare or train folders (their curves.csv), "
    "one panel per folder, side by side."
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The folders, the x axis, the statistic drawn, the strategies kept and the PNG written."""
    parser.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR", help="compare or train folders")
    parser.add_argument(
        "--x", choices=("rollouts", "updates", "env_steps", "wall_time"), default="rollouts", help="x axis"
    )
    parser.add_argument(
        "--stat",
        choices=("median-iqr", "mean-2std", "seeds"),
        default="median-iqr",
        help="median + inter-quartile band (default), mean +- 2 std, or one line per seed",
    )
    strategy_option(parser, "only these strategies")
    parser.add_argument("--out", type=Path, help="PNG to write (default: RUN_DIR/curves_<x>_<stat>.png)")


def run(args: argparse.Namespace) -> int:
    """Re-draw the curves of one or more finished folders (compare's or train's), one panel each, titled
    with its folder."""
    from trainers.experiments.jobs import panel_of, read_run_folder
    from trainers.experiments.plotting import plot_panels

    panels = [panel_of(str(folder), *read_run_folder(folder)) for folder in args.run_dirs]
    strategies = [canonical(name) for name in args.strategy] if args.strategy else None
    name = f"curves_{args.x}_{args.stat}.png"
    out = args.out or args.run_dirs[0] / name
    written = plot_panels(panels, out / name if out.is_dir() else out, args.x, args.stat, strategies)
    print(f"wrote {written}")
    return 0
