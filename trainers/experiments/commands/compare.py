"""``compare CONFIG``: the strategies of a config x seeds in parallel, then their summary."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from trainers.experiments.commands.options import (
    CONFIG_HELP,
    allow_plugins_option,
    at_least,
    canonical,
    strategy_option,
)

EPILOG = """\
The wall and CPU time of a comparison head its headline.md (README's Results shows those of the paper's
configs at --seeds 50: docs/results/compare/<config>/headline.md). --with-sb3 adds PPO, SAC, TD3 and A2C,
far slower than the default strategies on these one-step tasks. --quick (at most 2 seeds, 4 updates): a
smoke test.

Re-running into a folder that holds results is refused: --resume skips the runs already in
curves.csv and redoes the others (failed or interrupted ones), --overwrite deletes the old outputs.
Ctrl-C stops the workers and still writes summary.md and curves.png of what finished (exit 130).

"""

PARSER_OPTIONS: dict[str, Any] = {
    "description": "Run the strategies of CONFIG (default: the REPS family, CMA-ES and random search; "
    "SB3 agents with --with-sb3 or --strategy) for each seed in parallel processes and write "
    "OUT/tb/ (TensorBoard), OUT/curves.csv (appended as runs finish), OUT/failures.csv, "
    "OUT/curves.png and OUT/summary.md.",
    "epilog": EPILOG + CONFIG_HELP,
    "formatter_class": argparse.RawDescriptionHelpFormatter,
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG, the seeds and workers, the strategies, and what to do with a folder holding results."""
    parser.add_argument("config", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's seeds)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes, -1 = all cores (default: 2)")
    parser.add_argument("--out", type=Path, help="output folder (default: runs/compare/<config name>)")
    parser.add_argument("--quick", action="store_true", help="a smoke test: at most 2 seeds and 4 updates")
    parser.add_argument(
        "--backend",
        choices=("local", "loky", "ray"),
        default="local",
        help="local: worker processes of this machine (default; loky is an old name for it); "
        "ray: a Ray cluster (RAY_ADDRESS, else a local Ray)",
    )
    strategy_option(
        parser, "only these strategies of the config (a registered one it lacks runs with its defaults)"
    )
    parser.add_argument("--with-sb3", action="store_true", help="also run the config's SB3 agents (slow)")
    parser.add_argument(
        "--job-timeout", type=float, metavar="S", help="end a run after S seconds and record it as failed"
    )
    again = parser.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue OUT: skip the runs in curves.csv")
    again.add_argument("--overwrite", action="store_true", help="delete OUT's previous outputs first")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    allow_plugins_option(parser)


def run(args: argparse.Namespace) -> int:
    """Run the comparison of a config and print its summary (exit 130 after Ctrl-C, with what finished)."""
    from trainers.experiments.compare import compare, default_strategies, quick_config
    from trainers.experiments.config import load_config

    cfg = load_config(args.config, allow_plugins=args.allow_plugins)
    at_least(args.seeds, "--seeds", 1)
    jobs = (os.cpu_count() or 1) if args.jobs == -1 else at_least(args.jobs, "--jobs", 1)
    if args.job_timeout is not None and not args.job_timeout > 0:
        raise ValueError(f"--job-timeout: must be a positive number of seconds, got {args.job_timeout}")
    if args.quick:
        cfg = quick_config(cfg)
    seeds = min(args.seeds, cfg["seeds"]) if args.quick and args.seeds else args.seeds
    names = chosen_strategies(cfg, args.strategy, args.with_sb3, default_strategies(cfg))
    out = args.out or Path("runs") / "compare" / cfg["name"]
    kwargs = {"resume": args.resume, "overwrite": args.overwrite, "job_timeout": args.job_timeout}
    try:
        compare(cfg, out, seeds, jobs, args.backend, not args.no_progress, names, **kwargs)
    except KeyboardInterrupt:
        print(f"dreps-gym: interrupted; what finished is in {out} (continue with --resume)", file=sys.stderr)
        return 130
    print((out / "summary.md").read_text(encoding="utf-8"))
    print(f"wrote {out}/curves.csv, curves.png, summary.md; TensorBoard: tensorboard --logdir {out / 'tb'}")
    return 0


def chosen_strategies(
    cfg: dict[str, Any], chosen: list[str] | None, with_sb3: bool, default: list[str]
) -> list[str]:
    """The strategies to compare: ``--strategy``'s (a registered one the config lacks is added to it
    with its default parameters), else every one of the config with ``--with-sb3``, else ``default``."""
    if chosen:
        from trainers.strategies import STRATEGIES

        names = [canonical(name) for name in chosen]
        unknown = [name for name in names if name not in cfg["strategies"] and name not in STRATEGIES]
        if unknown:
            raise ValueError(
                f"--strategy: {unknown[0]!r} is neither in the config ({', '.join(cfg['strategies'])}) nor "
                f"a registered strategy ({', '.join(STRATEGIES)})"
            )
        for name in names:  # a registry strategy the config lacks runs with its default parameters
            cfg["strategies"].setdefault(name, {})
        return names
    return list(cfg["strategies"]) if with_sb3 else default
