"""The command line: ``python -m dreps_gym`` (also installed as ``dreps-gym``).

The top of the import graph: it may import everything, and nothing imports it but
``dreps_gym/__main__.py``. It imports only the standard library at import time (so does
``trainers/__init__``), so ``--help`` is fast, the ``dreps-gym`` script's SIGINT handler (:func:`entry`) is
in place a few milliseconds after Python starts, and the trainer (and with it torch and
stable-baselines3) is imported inside the commands' ``run``.

Every command is a module, listed in :data:`COMMANDS` as ``(name, module, help)``: ``module`` defines
``add_arguments(parser)`` and ``run(args) -> int``, imports nothing heavy at import time, and may set
``PARSER_OPTIONS``, keyword arguments of its parser (``description``, ``epilog``, ``formatter_class``;
the description is the help line otherwise). What is left here is what every command shares: the
parser, one error line and exit code 2 for a user's mistake, and Ctrl-C's exit code 130.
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
from typing import Any

#: The sub-commands, in ``--help``'s order: (name, module with add_arguments/run, one-line help).
COMMANDS: tuple[tuple[str, str, str], ...] = (
    (
        "train",
        "trainers.experiments.commands.train",
        "train from a YAML config, or any Gymnasium env with --env",
    ),
    ("compare", "trainers.experiments.commands.compare", "compare the strategies of a config over seeds"),
    (
        "plot",
        "trainers.experiments.commands.plot",
        "re-draw learning curves from finished compare or train folders",
    ),
    ("validate", "trainers.experiments.commands.validate", "check a YAML config"),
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


class _Version(argparse.Action):
    """``--version``: imports the package only when asked."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help="print the version")

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        from dreps_gym import __version__

        print(f"dreps-gym {__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (``python -m dreps_gym --help``): the commands of :data:`COMMANDS`."""
    from trainers.experiments.commands.options import CONFIG_HELP, strategy_names

    parser = argparse.ArgumentParser(
        prog="dreps-gym",
        description=DESCRIPTION.format(strategies=strategy_names()),
        epilog=CONFIG_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module, text in COMMANDS:
        command = importlib.import_module(module)
        options = {"description": text, **getattr(command, "PARSER_OPTIONS", {})}
        command.add_arguments(sub.add_parser(name, help=text, **options))
        sub.choices[name].set_defaults(func=command.run)
    return parser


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
    # ConfigError is a ValueError (a user-facing problem); an OSError is a file or folder the system
    # refused (disk full, permissions): one line each
    except (ValueError, TypeError, OSError) as err:
        print(f"dreps-gym: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
