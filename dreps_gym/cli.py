"""The command line: ``python -m dreps_gym`` (also installed as ``dreps-gym``).

This module imports only the standard library at import time: :mod:`dreps_gym` is the numpy/scipy core,
so the trainer (and with it torch and stable-baselines3) is imported inside the command functions.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

DESCRIPTION = """\
dreps-gym: REPS, nDREPS and DREPS episodic policy search on Gymnasium tasks.

Commands:
  train CONFIG     train the strategies of a YAML config, log to TensorBoard, save each model
  compare CONFIG   every strategy of a config x seeds in parallel: TensorBoard logs, curves.csv,
                   curves.png (mean +- 2 std) and summary.md (successes, final rewards, wall time)
  bench CONFIG     fixed-target benchmark: ERT and runtime ECDFs per target, COCO/BBOB
  validate CONFIG  check a config and print what it would run

A run writes OUT/<config name>/<strategy>_seed<N>_<k>/ holding the TensorBoard event file and
model.zip (k counts repeated runs). Watch them with:  tensorboard --logdir OUT
Reload a model in Python with:  from trainers import EpisodicTrainer; EpisodicTrainer.load(path, env)
The TensorBoard tags are listed in docs/tensorboard.md.
"""

CONFIG_HELP = """\
Config schema (YAML):
  name: multimodal2d                          run / folder name
  env: {id: dreps_gym/Multimodal2D-v0, kwargs: {}}
  n_rollouts: 100                             rollouts per policy update (N)
  updates: 40                                 total_timesteps = n_rollouts * updates
  init_std: 1.0                               initial policy N(init_mean or 0, init_std^2 I)
  init_mean: 0.0                              optional, a number or a list (one per parameter)
  n_envs: 1                                   optional, >1 shares the rollouts over sub-processes
  seeds: 50                                   seeds of a comparison (train uses --seed)
  threshold: -11.53                           optional success threshold on the policy mean's reward
  strategies: {reps: {epsilon: 0.5}, dreps: {epsilon: 0.5, n_reuse: 400}}
Unknown or invalid keys are rejected with a message naming the key.
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (``python -m dreps_gym --help``)."""
    parser = argparse.ArgumentParser(
        prog="dreps-gym",
        description=DESCRIPTION,
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    train = sub.add_parser(
        "train",
        help="train from a YAML config",
        description="Train the strategies of CONFIG (or only --strategy), log to TensorBoard and save the "
        "models. One timestep is one rollout.",
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    train.add_argument("config", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml")
    train.add_argument(
        "--strategy",
        action="append",
        metavar="S",
        help="strategy to train (repeatable; default: every strategy of the config). A registry name "
        "missing from the config runs with its default parameters.",
    )
    train.add_argument("--seed", type=int, default=0, help="random seed of the run (default: 0)")
    train.add_argument(
        "--total-timesteps",
        type=int,
        metavar="T",
        help="rollouts to train for (default: n_rollouts * updates from the config)",
    )
    train.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default: runs/)")
    train.add_argument("--n-envs", type=int, help="override the config's n_envs")
    train.add_argument("--verbose", type=int, default=0, help="1 prints the logged table every update")
    train.add_argument("--progress-bar", action="store_true", help="show a progress bar (tqdm + rich)")
    train.set_defaults(func=cmd_train)
    compare = sub.add_parser(
        "compare",
        help="compare the strategies of a config over seeds",
        description="Run every strategy of CONFIG (REPS family, CMA-ES, random search, SB3 agents) for "
        "each seed in parallel processes and write OUT/tb/ (TensorBoard), OUT/curves.csv, OUT/curves.png "
        "and OUT/summary.md.",
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    compare.add_argument("config", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml")
    compare.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's seeds)")
    compare.add_argument("--jobs", type=int, default=2, help="parallel processes (default: 2)")
    compare.add_argument("--out", type=Path, help="output folder (default: runs/compare/<config name>)")
    compare.add_argument("--quick", action="store_true", help="a smoke test: at most 2 seeds and 4 updates")
    compare.add_argument(
        "--backend",
        choices=("loky", "ray"),
        default="loky",
        help="loky: local processes (default); ray: a Ray cluster (RAY_ADDRESS, else a local Ray)",
    )
    compare.add_argument(
        "--strategy", action="append", metavar="S", help="only these strategies of the config (repeatable)"
    )
    compare.set_defaults(func=cmd_compare)
    from trainers import benchmark  # imports only the standard library and numpy at import time

    bench = sub.add_parser("bench", help="fixed-target benchmark: ERT, runtime ECDFs, COCO/BBOB")
    benchmark.add_arguments(bench)
    bench.set_defaults(func=benchmark.run)
    validate = sub.add_parser(
        "validate", help="check a YAML config", description="Check CONFIG and print it."
    )
    validate.add_argument("config", type=Path, help="YAML config file")
    validate.set_defaults(func=cmd_validate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m dreps_gym`` and the ``dreps-gym`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except ValueError as err:  # ConfigError is a ValueError: a user-facing problem, not a crash
        print(f"dreps-gym: error: {err}", file=sys.stderr)
        return 2


def cmd_validate(args: argparse.Namespace) -> int:
    """Validate a config and print a summary of what ``train`` would run."""
    from trainers.config import load_config

    cfg = load_config(args.config)
    print(f"{args.config}: valid")
    print(
        f"  name {cfg['name']}, env {cfg['env']['id']}, "
        f"{cfg['n_rollouts']} rollouts x {cfg['updates']} updates"
    )
    for name, params in cfg["strategies"].items():
        print(f"  {name}: {params}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Run the comparison of a config and print its summary."""
    from trainers.compare import compare, quick_config
    from trainers.config import load_config

    cfg = load_config(args.config)
    if args.seeds is not None and args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    if args.quick:
        cfg = quick_config(cfg)
    seeds = min(args.seeds, cfg["seeds"]) if args.quick and args.seeds else args.seeds
    out = args.out or Path("runs") / "compare" / cfg["name"]
    compare(cfg, out, seeds=seeds, jobs=args.jobs, backend=args.backend, strategies=args.strategy)
    print((out / "summary.md").read_text(encoding="utf-8"))
    print(f"wrote {out}/curves.csv, curves.png, summary.md; TensorBoard: tensorboard --logdir {out / 'tb'}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    """Train each selected strategy of the config once (seed ``--seed``) and save it."""
    from trainers.config import load_config

    cfg = load_config(args.config)
    if args.total_timesteps is not None and args.total_timesteps < 1:
        raise ValueError(f"--total-timesteps must be >= 1, got {args.total_timesteps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    names = args.strategy or list(cfg["strategies"])
    total = args.total_timesteps or cfg["total_timesteps"]
    log_dir = args.out / cfg["name"]
    for name in names:
        model_path = _train_one(cfg, name, args, total, log_dir)
        print(f"{name}: trained {total} rollouts (seed {args.seed}); model saved to {model_path}")
    print(f"TensorBoard logs in {log_dir}  ->  tensorboard --logdir {args.out}")
    return 0


def _train_one(cfg: dict[str, Any], name: str, args: argparse.Namespace, total: int, log_dir: Path) -> Path:
    from trainers.strategies import STRATEGIES
    from trainers.trainer import EpisodicTrainer

    if name not in STRATEGIES:
        return _train_sb3_agent(cfg, name, args, total, log_dir)
    model = EpisodicTrainer(
        cfg["env"]["id"],
        strategy=name,
        n_rollouts=cfg["n_rollouts"],
        init_mean=cfg["init_mean"],
        init_std=cfg["init_std"],
        tensorboard_log=str(log_dir),
        seed=args.seed,
        verbose=args.verbose,
        n_envs=args.n_envs or cfg["n_envs"],
        env_kwargs=cfg["env"]["kwargs"],
        **cfg["strategies"].get(name, {}),
    )
    try:
        model.learn(total, tb_log_name=f"{name}_seed{args.seed}", progress_bar=args.progress_bar)
        model_path = Path(model.logger.get_dir() or log_dir) / "model.zip"
        model.save(model_path)
    finally:
        model.logger.close()
        if model.env is not None:
            model.env.close()
    return model_path


def _train_sb3_agent(
    cfg: dict[str, Any], name: str, args: argparse.Namespace, total: int, log_dir: Path
) -> Path:
    """Train a baseline SB3 agent of the config (same env, rollout budget and seed) and save it."""
    from trainers.baselines import SB3_AGENTS, train_agent
    from trainers.strategies import STRATEGIES

    if name not in SB3_AGENTS:
        known = sorted(set(STRATEGIES) | set(SB3_AGENTS))
        raise ValueError(f"--strategy {name!r} is unknown; choose from {known}")
    updates = max(1, total // cfg["n_rollouts"])
    model_path = log_dir / f"{name}_seed{args.seed}" / "model.zip"
    params = cfg["strategies"].get(name, {})
    train_agent(
        name,
        cfg["env"]["id"],
        cfg["env"]["kwargs"],
        cfg["n_rollouts"],
        updates,
        args.seed,
        str(log_dir),
        params,
        save_path=model_path,
    )
    return model_path
