"""The command line: ``python -m dreps_gym`` (also installed as ``dreps-gym``).

The top of the import graph: it may import everything, and nothing imports it but
``dreps_gym/__main__.py``. It imports only the standard library at import time (so does
``trainers/__init__``), so ``--help`` is fast, the ``dreps-gym`` script's SIGINT handler (:func:`entry`) is
in place a few milliseconds after Python starts, and the trainer (and with it torch and
stable-baselines3) is imported inside the command functions.

Adding a command from another module takes one entry in :data:`COMMANDS`: ``(name, module, help)``, where
``module`` defines ``add_arguments(parser)`` and ``run(args) -> int`` (and imports nothing heavy at
import time).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

#: Sub-commands defined in their own modules: (name, module with add_arguments/run, one-line help).
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("replay", "trainers.experiments.replay", "run a saved model, print its result, write a GIF/MP4/PNG"),
    ("evaluate", "trainers.experiments.evaluate", "score a saved model's policy mean over many episodes"),
    ("bench", "trainers.experiments.bench.command", "fixed-target benchmark: ERT, runtime ECDFs, COCO/BBOB"),
    ("docs", "trainers.experiments.results_blocks", "copy docs/results/ files into README's results blocks"),
    (
        "tune",
        "trainers.experiments.tune",
        "an Optuna study of a strategy's hyperparameters on a Gymnasium env",
    ),
)

DESCRIPTION = """\
dreps-gym: REPS, nDREPS and DREPS episodic policy search on Gymnasium tasks.

Commands:
  train CONFIG     train the strategies of a YAML config, save each model, print its result
  train --env ID   train any Gymnasium env with a Box action space (defaults: configs/hyperparams/)
  compare CONFIG   the strategies of a config x seeds in parallel (SB3 agents opt-in): TensorBoard
                   logs, curves.csv, curves.png (median + IQR), summary.md (successes, rewards, time)
  plot RUN_DIR     re-draw the curves of finished compare or train folders (no re-run)
  validate CONFIG  check a config and print what it would run
  replay MODEL     run a saved policy: print reward and info, film it (GIF/MP4; PNG in 2-D)
  evaluate MODEL   score a saved policy mean: mean ± std and 95 % interval over 100 evaluation episodes
  bench CONFIG     fixed-target benchmark: ERT and runtime ECDFs per target, COCO/BBOB
  docs             copy the measured figures (docs/results/) into README's and the docs' results blocks
  tune --env ID    an Optuna study of a strategy's hyperparameters (TPE, median pruner, SQLite/journal)

Strategies: {strategies} (case-insensitive).

A train run writes OUT/<config name>/<strategy>_seed<N>_<k>/ holding the TensorBoard event file,
model.zip and curve.png (k counts repeated runs; SB3 agents too). Watch them with:
  tensorboard --logdir OUT
Reload a model in Python with:  from trainers import EpisodicTrainer; EpisodicTrainer.load(path, env)
(SB3 agents: PPO.load(path)). The TensorBoard tags are listed in docs/tensorboard.md.
"""

CONFIG_HELP = """\
Config schema (YAML):
  name: multimodal2d                          run / folder name (one path component)
  env: {id: dreps_gym/Multimodal2D-v0, kwargs: {}}
  n_rollouts: 100                             rollouts per policy update (N)
  updates: 40                                 total_timesteps = n_rollouts * updates
  init_std: 1.0                               initial policy N(init_mean or 0, init_std^2 I)
  init_mean: 0.0                              optional, a number or a list (one per parameter)
  n_envs: 1                                   optional, >1 shares the rollouts over sub-processes
  seeds: 50                                   seeds of a comparison (train uses --seed)
  threshold: -11.53                           optional success threshold on the policy mean's reward
  plugins: [my_package.strategies]            optional, modules registering more strategies
  evaluation: {n_episodes: 10, every: 200, final_episodes: 100}
                                              optional, step envs: how the policy mean is scored
  strategies: {reps: {epsilon: 0.5}, dreps: {epsilon: 0.5, n_reuse: 400}}
Unknown or invalid keys are rejected with a message naming the key.
"""

COMPARE_EPILOG = """\
The wall and CPU time of a comparison head its headline.md (README's Results shows those of the paper's
configs at --seeds 50: docs/results/compare/<config>/headline.md). --with-sb3 adds PPO, SAC, TD3 and A2C,
far slower than the default strategies on these one-step tasks. --quick (at most 2 seeds, 4 updates): a
smoke test.

Re-running into a folder that holds results is refused: --resume skips the runs already in
curves.csv and redoes the others (failed or interrupted ones), --overwrite deletes the old outputs.
Ctrl-C stops the workers and still writes summary.md and curves.png of what finished (exit 130).

"""


class _Version(argparse.Action):
    """``--version``: imports the package only when asked."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="print the version")

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        from dreps_gym import __version__

        print(f"dreps-gym {__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (``python -m dreps_gym --help``)."""
    parser = argparse.ArgumentParser(
        prog="dreps-gym",
        description=DESCRIPTION.format(strategies=strategy_names()),
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_train(sub)
    _add_compare(sub)
    _add_plot(sub)
    validate = sub.add_parser(
        "validate", help="check a YAML config", description="Check CONFIG and print it."
    )
    validate.add_argument("config", type=Path, help="YAML config file")
    _allow_plugins_option(validate)
    validate.set_defaults(func=cmd_validate)
    for name, module, text in COMMANDS:
        command = importlib.import_module(module)
        command.add_arguments(sub.add_parser(name, help=text, description=text))
        sub.choices[name].set_defaults(func=command.run)
    return parser


def strategy_names() -> str:
    """The registry's strategies and the baselines' agents, as ``--help`` lists them."""
    try:
        from trainers.experiments.baselines import SB3_AGENTS
        from trainers.strategies import STRATEGIES
    except ImportError as err:  # the help still prints; the command will give the install hint
        return f"(unavailable: {err})"
    return f"{', '.join(STRATEGIES)}; SB3 agents: {', '.join(SB3_AGENTS)}"


def _strategy_option(parser: argparse.ArgumentParser, text: str) -> None:
    parser.add_argument(
        "--strategy",
        action="append",
        metavar="S",
        type=str.lower,
        help=f"{text} (repeatable, case-insensitive; {strategy_names()})",
    )


def _add_train(sub: Any) -> None:
    train = sub.add_parser(
        "train",
        help="train from a YAML config, or any Gymnasium env with --env",
        description="Train the strategies of CONFIG (or only --strategy), log to TensorBoard, save the "
        "models and print each one's result (final reward of the policy mean, rollouts, wall time). "
        "One timestep is one rollout. Each run writes OUT/<config name>/<strategy>_seed<N>_<k>/ with "
        "the event file, model.zip and curve.png. Without a CONFIG, --env ID trains a step-based "
        "Gymnasium env through the episodic wrapper with the defaults of configs/hyperparams/gym.yml "
        "(or a fallback rule for ids it lacks), as rl-baselines3-zoo does.",
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    train.add_argument(
        "config", nargs="?", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml"
    )
    train.add_argument("--env", metavar="ID", help="a Gymnasium id with a Box action space, e.g. Reacher-v5")
    train.add_argument("--episodes", type=int, metavar="E", help="--env: episodes to train for (the budget)")
    train.add_argument(
        "--params",
        nargs="+",
        metavar="KEY:VALUE",
        help="--env: override entries of the table's row, e.g. init_std:0.3 n_reuse:40 policy:rbf",
    )
    train.add_argument("--hyperparams", type=Path, metavar="FILE", help="--env: another per-env table")
    _strategy_option(
        train,
        "strategy to train (default: every strategy of the config, dreps with --env; a registry name "
        "missing from the config runs with its default parameters)",
    )
    train.add_argument("--seed", type=int, default=0, help="random seed of the run (default: 0)")
    train.add_argument(
        "--total-timesteps",
        type=int,
        metavar="T",
        help="rollouts to train for (default: n_rollouts * updates from the config)",
    )
    train.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default: runs/)")
    train.add_argument("--n-envs", type=int, help="override the config's n_envs (>= 1)")
    _rollout_options(train)
    train.add_argument("--verbose", type=int, default=0, help="1 prints the logged table every update")
    train.add_argument("--progress-bar", action="store_true", help="show a progress bar (tqdm + rich)")
    _allow_plugins_option(train)
    train.set_defaults(func=cmd_train)


def _allow_plugins_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-plugins",
        action="store_true",
        help="let the config import the modules it names (plugins:, an env.id written module:id); a "
        "config that names one is refused without it, since importing a module runs its code",
    )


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


def _add_compare(sub: Any) -> None:
    compare = sub.add_parser(
        "compare",
        help="compare the strategies of a config over seeds",
        description="Run the strategies of CONFIG (default: the REPS family, CMA-ES and random search; "
        "SB3 agents with --with-sb3 or --strategy) for each seed in parallel processes and write "
        "OUT/tb/ (TensorBoard), OUT/curves.csv (appended as runs finish), OUT/failures.csv, "
        "OUT/curves.png and OUT/summary.md.",
        epilog=COMPARE_EPILOG + CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    compare.add_argument("config", type=Path, help="YAML config file, e.g. configs/multimodal2d.yaml")
    compare.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's seeds)")
    compare.add_argument(
        "--jobs", type=int, default=2, help="parallel processes, -1 = all cores (default: 2)"
    )
    compare.add_argument("--out", type=Path, help="output folder (default: runs/compare/<config name>)")
    compare.add_argument("--quick", action="store_true", help="a smoke test: at most 2 seeds and 4 updates")
    compare.add_argument(
        "--backend",
        choices=("local", "loky", "ray"),
        default="local",
        help="local: worker processes of this machine (default; loky is an old name for it); "
        "ray: a Ray cluster (RAY_ADDRESS, else a local Ray)",
    )
    _strategy_option(
        compare, "only these strategies of the config (a registered one it lacks runs with its defaults)"
    )
    compare.add_argument("--with-sb3", action="store_true", help="also run the config's SB3 agents (slow)")
    compare.add_argument(
        "--job-timeout", type=float, metavar="S", help="end a run after S seconds and record it as failed"
    )
    again = compare.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue OUT: skip the runs in curves.csv")
    again.add_argument("--overwrite", action="store_true", help="delete OUT's previous outputs first")
    compare.add_argument("--no-progress", action="store_true", help="no progress bar")
    _allow_plugins_option(compare)
    compare.set_defaults(func=cmd_compare)


def _add_plot(sub: Any) -> None:
    from_here = "re-draw learning curves from finished compare or train folders"
    plot = sub.add_parser(
        "plot",
        help=from_here,
        description=f"{from_here.capitalize()} (their curves.csv), one panel per folder, side by side.",
    )
    plot.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR", help="compare or train folders")
    plot.add_argument(
        "--x", choices=("rollouts", "updates", "env_steps", "wall_time"), default="rollouts", help="x axis"
    )
    plot.add_argument(
        "--stat",
        choices=("median-iqr", "mean-2std", "seeds"),
        default="median-iqr",
        help="median + inter-quartile band (default), mean +- 2 std, or one line per seed",
    )
    _strategy_option(plot, "only these strategies")
    plot.add_argument("--out", type=Path, help="PNG to write (default: RUN_DIR/curves_<x>_<stat>.png)")
    plot.set_defaults(func=cmd_plot)


def entry() -> None:
    """The process's entry point (the ``dreps-gym`` script, ``python -m dreps_gym``): :func:`main`, then
    exit with its code.

    Ctrl-C exits 130 from here on: before :func:`main` installs its handler and after it restores this
    one, a SIGINT ends the process at once. An interrupted command leaves with ``os._exit(130)`` once its
    own clean-up is done, skipping the interpreter's shutdown, after which an interrupted ``train``
    was seen to die by SIGINT (exit -2) although it had printed its message and returned 130.
    """
    global _grace_seconds
    signal.signal(signal.SIGINT, _exit_130)
    _grace_seconds = INTERRUPT_GRACE_SECONDS
    code = main()
    if code == 130:
        with contextlib.suppress(OSError):  # a closed pipe must not keep the process from exiting
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(130)
    sys.exit(code)


#: Seconds a command of the ``dreps-gym`` process may take to clean up after Ctrl-C before the process
#: exits 130 anyway: a library that swallows the ``KeyboardInterrupt`` (an ``except BaseException``, a
#: ``__del__``) would otherwise leave it running. In-process :func:`main` calls (tests) never exit.
INTERRUPT_GRACE_SECONDS = 60.0
_grace_seconds: float | None = None


def _say(text: str) -> None:
    """One line on stderr from a signal handler or a timer: ``os.write``, and never an error (the
    reading end of stderr may be gone)."""
    with contextlib.suppress(OSError):
        os.write(2, f"{text}\n".encode())


def _exit_130(signum: int, frame: Any) -> None:
    _say("dreps-gym: interrupted")
    os._exit(130)


def _give_up(grace: float) -> None:
    _say(f"dreps-gym: interrupted, and still running {grace:g} s later; exiting now")
    os._exit(130)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m dreps_gym`` and the ``dreps-gym`` console script; returns the exit code.

    User errors (bad config, bad option, missing extra) print one line, never a traceback. Ctrl-C exits
    130 at any moment: the handler is installed before anything else runs (a second Ctrl-C during the
    clean-up exits at once, also 130).
    """
    with _interrupts_exit_130():
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            if args.command is None:
                parser.print_help()
                return 2
            return _run(args)
        except KeyboardInterrupt:
            _say("dreps-gym: interrupted")
            return 130


@contextlib.contextmanager
def _interrupts_exit_130() -> Iterator[None]:
    """The first SIGINT raises ``KeyboardInterrupt`` (commands clean up and exit 130) and, in the
    ``dreps-gym`` process, starts the :data:`INTERRUPT_GRACE_SECONDS` timer; a second one ends the
    process at once with 130. The previous handler comes back afterwards (``main`` may be called
    in-process, by tests)."""

    def interrupted(signum: int, frame: Any) -> None:
        signal.signal(signal.SIGINT, again)
        if _grace_seconds is not None:
            timer = threading.Timer(_grace_seconds, _give_up, (_grace_seconds,))
            timer.daemon = True
            timer.start()
        raise KeyboardInterrupt

    def again(signum: int, frame: Any) -> None:
        _say("dreps-gym: interrupted again; exiting now")
        remote = sys.modules.get("trainers.remote")  # a Ray it started would outlive os._exit
        if remote is not None:
            remote.kill_own_ray()
        os._exit(130)

    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only
        return
    previous = signal.signal(signal.SIGINT, interrupted)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except ModuleNotFoundError as err:
        from dreps_gym.extras import describe

        print(f"dreps-gym: error: {describe(err)}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as err:  # ConfigError is a ValueError: a user-facing problem
        print(f"dreps-gym: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    except OSError as err:  # a file or folder the system refused (disk full, permissions): one line
        print(f"dreps-gym: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2


def _option(value: int | None, name: str, minimum: int) -> int | None:
    if value is not None and value < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {value}")
    return value


def cmd_validate(args: argparse.Namespace) -> int:
    """Validate a config and print a summary of what ``train`` would run."""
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


def cmd_compare(args: argparse.Namespace) -> int:
    """Run the comparison of a config and print its summary."""
    from trainers.experiments.compare import compare, default_strategies, quick_config
    from trainers.experiments.config import load_config

    cfg = load_config(args.config, allow_plugins=args.allow_plugins)
    _option(args.seeds, "--seeds", 1)
    jobs = (os.cpu_count() or 1) if args.jobs == -1 else _option(args.jobs, "--jobs", 1)
    if args.job_timeout is not None and not args.job_timeout > 0:
        raise ValueError(f"--job-timeout: must be a positive number of seconds, got {args.job_timeout}")
    if args.quick:
        cfg = quick_config(cfg)
    seeds = min(args.seeds, cfg["seeds"]) if args.quick and args.seeds else args.seeds
    names = _compare_strategies(cfg, args.strategy, args.with_sb3, default_strategies(cfg))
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


def _compare_strategies(
    cfg: dict[str, Any], chosen: list[str] | None, with_sb3: bool, default: list[str]
) -> list[str]:
    if chosen:
        from trainers.strategies import STRATEGIES

        names = [_canonical(name) for name in chosen]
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


def _canonical(name: str) -> str:
    from trainers.arguments import canonical_name

    return canonical_name(name)


def cmd_train(args: argparse.Namespace) -> int:
    """Train each selected strategy of the config once (seed ``--seed``), save it and print its result.

    Ctrl-C keeps what finished: the interrupted run's folder gets its model and the curve of its
    finished updates, and the command exits 130.
    """
    from trainers.experiments.folders import output_folder
    from trainers.experiments.jobs import RunInterrupted

    cfg = _train_config(args)
    _option(args.total_timesteps, "--total-timesteps", 1)
    _option(args.seed, "--seed", 0)
    _option(args.n_envs, "--n-envs", 1)
    _option(args.rollout_workers, "--rollout-workers", 1)
    names = [_canonical(name) for name in args.strategy] if args.strategy else list(cfg["strategies"])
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

    _option(args.episodes, "--episodes", 1)
    strategies = [_canonical(name) for name in args.strategy or ["dreps"]]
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


def cmd_plot(args: argparse.Namespace) -> int:
    """Re-draw the curves of one or more finished folders (compare's or train's), one panel each, titled
    with its folder."""
    from trainers.experiments.jobs import panel_of, read_run_folder
    from trainers.experiments.plotting import plot_panels

    panels = [panel_of(str(folder), *read_run_folder(folder)) for folder in args.run_dirs]
    strategies = [_canonical(name) for name in args.strategy] if args.strategy else None
    name = f"curves_{args.x}_{args.stat}.png"
    out = args.out or args.run_dirs[0] / name
    written = plot_panels(panels, out / name if out.is_dir() else out, args.x, args.stat, strategies)
    print(f"wrote {written}")
    return 0
