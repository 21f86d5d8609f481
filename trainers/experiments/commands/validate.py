"""``validate CONFIG``: check an experiment or benchmark config and print what it would run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trainers.experiments.commands.options import allow_plugins_option

PARSER_OPTIONS: dict[str, Any] = {"description": "Check CONFIG and print it."}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG and ``--allow-plugins`` (a config's plugins are imported to check their strategies)."""
    parser.add_argument("config", type=Path, help="YAML config file")
    allow_plugins_option(parser)


def run(args: argparse.Namespace) -> int:
    """Validate a config and print a summary of what ``train`` (or ``bench``) would run."""
    from trainers.experiments.bench import config as bench
    from trainers.experiments.config import load_config

    raw = bench.load_bench_config(args.config)
    if bench.is_bench_config(raw):
        try:
            lines = bench.describe(bench.normalise_config(raw))
        except ValueError as err:
            raise ValueError(f"{args.config}: {err}") from None
        print("\n".join([f"{args.config}: valid (a benchmark config: python -m dreps_gym bench)", *lines]))
        return 0
    cfg = load_config(args.config, allow_plugins=args.allow_plugins)
    print(f"{args.config}: valid")
    print(
        f"  name {cfg['name']}, env {cfg['env']['id']}, "
        f"{cfg['n_rollouts']} rollouts x {cfg['updates']} updates"
    )
    for name, params in cfg["strategies"].items():
        print(f"  {name}: {params}")
    return 0
