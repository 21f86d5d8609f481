"""``train CONFIG`` / ``train --env ID``: train strategies once each, save the models, print the results."""

from __future__ import annotations

import argparse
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

PARSER_OPTIONS: dict[str, Any] = {
    "description": "Train the strategies of CONFIG (or only --strategy), log to TensorBoard, save the "
    "models and print each one's result (final reward of the policy mean, rollouts, wall time). "
    "One timestep is one rollout. Each run writes OUT/<config name>/<strategy>_seed<N>_<k>/ with "
    "the event file, model.zip and curve.png. Without a CONFIG, --env ID trains a step-based "
    "Gymnasium env through the episodic wrapper with the defaults of configs/hyperparams/gym.yml "
    "(or a fallback rule for ids it lacks), as rl-baselines3-zoo does.",
    "epilog": CONFIG_HELP,
    "formatter_class": argparse.RawDescriptionHelpFormatter,
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG or ``--env ID`` (with its table options), the run's seed and budget, and where it runs."""
    parser.add_argument(
        "config", nargs="?", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml"
    )
    parser.add_argument("--env", metavar="ID", help="a Gymnasium id with a Box action space, e.g. Reacher-v5")
    parser.add_argument("--episodes", type=int, metavar="E", help="--env: episodes to train for (the budget)")
    parser.add_argument(
        "--params",
        nargs="+",
        metavar="KEY:VALUE",
        help="--env: override entries of the table's row, e.g. init_std:0.3 n_reuse:40 policy:rbf",
    )
    parser.add_argument("--hyperparams", type=Path, metavar="FILE", help="--env: another per-env table")
    strategy_option(
        parser,
        "strategy to train (default: every strategy of the config, dreps with --env; a registry name "
        "missing from the config runs with its default parameters)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed of the run (default: 0)")
    parser.add_argument(
        "--total-timesteps",
        type=int,
        metavar="T",
        help="rollouts to train for (default: n_rollouts * updates from the config)",
    )
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default: runs/)")
    parser.add_argument("--n-envs", type=int, help="override the config's n_envs (>= 1)")
    _rollout_options(parser)
    parser.add_argument("--verbose", type=int, default=0, help="1 prints the logged table every update")
    parser.add_argument("--progress-bar", action="store_true", help="show a progress bar (tqdm + rich)")
    allow_plugins_option(parser)


def _rollout_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--rollout-backend",
        choices=("local", "vector", "ray"),
        default="local",
        help="where a batch's rollouts run: in this process (default), vector: K worker processes, "
        "ray: K Ray actors (RAY_ADDRESS joins a cluster)",
    )
    parser.add_argument(
        "--rollout-workers", type=int, metavar="K", help="workers of vector/ray (default 2, at most 128)"
    )
    parser.add_argument(
        "--rollout-timeout",
        type=float,
        metavar="SECONDS",
        help="seconds one θ's rollout may take on a vector/ray worker before it is stopped (default 600)",
    )


def run(args: argparse.Namespace) -> int:
    """Train each selected strategy of the config once (seed ``--seed``), save it and print its result.

    Ctrl-C keeps what finished: the interrupted run's folder gets its model and the curve of its
    finished updates, and the command exits 130.
    """
    from trainers.experiments.folders import output_folder
    from trainers.experiments.jobs import RunInterrupted

    cfg = _train_config(args)
    at_least(args.total_timesteps, "--total-timesteps", 1)
    at_least(args.seed, "--seed", 0)
    at_least(args.n_envs, "--n-envs", 1)
    at_least(args.rollout_workers, "--rollout-workers", 1)
    names = [canonical(name) for name in args.strategy] if args.strategy else list(cfg["strategies"])
    _check_trainable(names)
    total = args.total_timesteps or cfg["total_timesteps"]
    log_dir = output_folder(args.out / cfg["name"])
    for name in names:
        try:
            result = _train_one(cfg, name, args, total, log_dir)
        except RunInterrupted as stop:
            _keep_interrupted(cfg, name, stop, log_dir)
            return 130
        run_dir = Path(result.extra["run_dir"] or log_dir)
        print(
            f"{name}: final reward of the policy mean {result.final_reward:.6g}{_final_score(result)} after "
            f"{result.curve[-1][0]} rollouts ({len(result.curve) - 1} updates, seed {args.seed}) in "
            f"{result.wall_seconds:.1f} s; model saved to {run_dir / 'model.zip'}, "
            f"curve {run_dir / 'curve.png'}"
        )
    print(f"TensorBoard logs in {log_dir}  ->  tensorboard --logdir {args.out}")
    return 0


def _keep_interrupted(cfg: dict[str, Any], name: str, stop: Any, log_dir: Path) -> None:
    """After Ctrl-C in ``train``: the run folder gets the curve of the finished updates (model.zip was
    saved by the job), and one line says where."""
    from trainers.experiments.jobs import write_run_folder

    result = stop.result
    if result is None:
        print(f"dreps-gym: interrupted before {name}'s first update finished; nothing saved", file=sys.stderr)
        return
    run_dir = Path(result.extra["run_dir"] or log_dir)
    write_run_folder(cfg, result, run_dir)
    print(
        f"dreps-gym: interrupted; what {name} finished ({len(result.curve) - 1} updates on the curve) is in "
        f"{run_dir}: model.zip, curves.csv, curve.png",
        file=sys.stderr,
    )


def _final_score(result: Any) -> str:
    """The last policy's evaluation score, on a step env (its one-episode reward says little there)."""
    final = result.evaluations.get(int(result.curve[-1][0])) if result.curve else None
    if final is None:
        return ""
    mean, std, episodes = final
    return f" (one episode; score over {episodes} evaluation episodes {mean:.6g} ± {std:.3g})"


def _train_config(args: argparse.Namespace) -> dict[str, Any]:
    """The config of ``train``: the YAML file, or (``--env``) the per-env table's row for the env."""
    if args.config is not None and args.env is not None:
        raise ValueError("train: give a CONFIG or --env ID, not both")
    if args.env is None:
        if args.config is None:
            raise ValueError("train: give a CONFIG file or --env ID")
        for option in ("episodes", "params", "hyperparams"):
            if getattr(args, option) is not None:
                raise ValueError(f"--{option}: only with --env (a config sets its own)")
        from trainers.experiments.config import load_config

        return load_config(args.config, allow_plugins=args.allow_plugins)
    from trainers.experiments.zoo import describe, parse_params, zoo_config

    at_least(args.episodes, "--episodes", 1)
    strategies = [canonical(name) for name in args.strategy or ["dreps"]]
    if len(strategies) != 1:
        raise ValueError("--env trains one --strategy at a time")
    args.strategy = strategies
    cfg, source = zoo_config(
        args.env, strategies[0], args.episodes, parse_params(args.params), args.hyperparams
    )
    print(describe(cfg, strategies[0], source))
    return cfg


def _check_trainable(names: list[str]) -> None:
    from trainers.experiments.baselines import SB3_AGENTS
    from trainers.strategies import STRATEGIES

    known = sorted(set(STRATEGIES) | set(SB3_AGENTS))
    for name in names:
        if name not in known:
            raise ValueError(f"--strategy: {name!r} is unknown; choose from {', '.join(known)}")


def _train_one(cfg: dict[str, Any], name: str, args: argparse.Namespace, total: int, log_dir: Path) -> Any:
    """One run through the runner's job (same curve, TensorBoard and layout as compare), then its figure."""
    from trainers.experiments.jobs import JobOptions, run_job, write_run_folder

    options = JobOptions(
        total_timesteps=total,
        n_envs=args.n_envs or cfg["n_envs"],
        verbose=args.verbose,
        progress_bar=args.progress_bar,
        save_model=True,
        image_interval=10,  # the trainer's default: train/policy_image on the 2-D task
        rollout_backend=args.rollout_backend,
        rollout_workers=args.rollout_workers,
        rollout_timeout=args.rollout_timeout,
    )
    result = run_job(cfg, name, args.seed, str(log_dir), options)
    write_run_folder(cfg, result, Path(result.extra["run_dir"] or log_dir))
    return result
