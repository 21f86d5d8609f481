"""``dreps-gym tune``: an Optuna study of one strategy's hyperparameters on one Gymnasium env.

Each trial trains the strategy with ``train --env``'s config (:func:`trainers.experiments.zoo.zoo_config`,
its row overridden by the trial's values) for ``--budget`` episodes, in :data:`REPORTS` chunks; after each
chunk the policy mean's evaluation score is reported to Optuna's median pruner, which may end the trial
there. The objective is the last score, over ``--final-episodes`` episodes. Scores follow the project's
evaluation protocol (:mod:`envs.evaluation`): episodes on seeds above every seed a training batch can
draw, here those of :data:`TUNE_EVAL_SEED` for every trial, so no trial is scored on an episode it
trained on and all are scored on the same ones.

The study lives in an Optuna storage (default ``sqlite:///OUT/study.db``; any RDB URL; ``journal:PATH`` or
a ``.log`` path for Optuna's journal file), so several ``tune`` processes on one storage and study name add
their trials to one study, and a killed process loses only the trial it was running. The study's settings
(env, budget, strategy, search space, final episodes) are its user attributes: a command whose settings
differ is refused, naming the difference. The best trial so far is written as a row of the per-env table,
``OUT/hyperparams.yml``, which ``train --env ID --hyperparams OUT/hyperparams.yml`` reads as it is.

The search space of every strategy is :data:`SEARCH_SPACE` (documented in ``docs/tuning.md``).
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: The run seed whose evaluation seeds (``envs.evaluation.evaluation_seeds``) score every trial: the same
#: episodes for all trials, above every training seed, and not those of runs seeded 0, 1, 2, ... that
#: later report the tuned settings.
TUNE_EVAL_SEED = 1_000_003
#: Points per trial at which the score is reported to the pruner (the last one is the objective).
REPORTS = 4
#: IPOP restarts of a REPS-family trial whose ``restarts`` is on (population doubling per restart).
RESTARTS_ON = 9
#: Evaluation episodes of a final score (``--final-episodes``), as a config's ``evaluation.final_episodes``.
MAX_FINAL_EPISODES = 10_000
#: Trials one process runs at once (``--n-jobs``: threads).
MAX_JOBS = 64
#: Heartbeat of a trial in an RDB storage (seconds) and how long a silent trial may go before the next
#: process marks it failed: a killed process's trial stops beating.
HEARTBEAT_SECONDS = 10
GRACE_SECONDS = 60

_REPS_SPACE: dict[str, tuple[Any, ...]] = {
    "init_std": ("log", 0.01, 3.0),
    "n_rollouts": ("int", 5, 50),
    "epsilon": ("log", 0.1, 2.0),
    "reuse_factor": ("int", 0, 8),
    "restarts": ("choice", False, True),
}
_CMA_SPACE: dict[str, tuple[Any, ...]] = {"init_std": ("log", 0.01, 3.0), "popsize": ("int", 4, 64)}
#: The search space of each strategy: parameter -> ``("log", low, high)`` (a float, sampled on a log
#: scale), ``("int", low, high)`` or ``("choice", value, ...)``. ``reuse_factor`` F sets ``n_reuse = F·N``
#: and ``restarts`` on means :data:`RESTARTS_ON` IPOP restarts; ARS' ``n_top`` is drawn in [1, ``n_delta``].
SEARCH_SPACE: dict[str, dict[str, tuple[Any, ...]]] = {
    "dreps": _REPS_SPACE,
    "ndreps": _REPS_SPACE,
    "reps": _REPS_SPACE,
    "cmaes": _CMA_SPACE,
    "lra-cma": _CMA_SPACE,
    "sep-cma": _CMA_SPACE,
    "ars": {
        "learning_rate": ("log", 1e-3, 0.1),
        "delta_std": ("log", 1e-3, 0.1),
        "n_delta": ("int", 1, 32),
        "n_top": ("int", 1, 32),
    },
}
#: Parameters of the space that are not a strategy's own keyword: the run's, or turned into one.
_DERIVED = {"init_std", "n_rollouts", "reuse_factor", "restarts"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``dreps-gym tune``."""
    parser.add_argument("--env", required=True, metavar="ID", help="a Gymnasium id, as for train --env")
    parser.add_argument("--strategy", required=True, type=str.lower, help=f"one of {', '.join(SEARCH_SPACE)}")
    parser.add_argument("--trials", type=int, required=True, metavar="T", help="trials this process adds")
    parser.add_argument("--budget", type=int, required=True, metavar="EPISODES", help="episodes per trial")
    parser.add_argument(
        "--storage",
        metavar="URL",
        help="an Optuna RDB URL (default sqlite:///OUT/study.db), journal:PATH or PATH.log (journal file)",
    )
    parser.add_argument("--study", metavar="NAME", help="study name (default: ENV-STRATEGY)")
    parser.add_argument("--n-jobs", type=int, default=1, metavar="K", help="trials run at once (threads)")
    parser.add_argument("--out", type=Path, help="output folder (default: runs/tune/<study name>)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the TPE sampler (default 0)")
    parser.add_argument("--hyperparams", type=Path, metavar="FILE", help="the per-env table to start from")
    parser.add_argument(
        "--final-episodes",
        type=int,
        metavar="E",
        help="evaluation episodes of a trial's final score, the objective (default: the evaluation "
        "protocol's final score, 100)",
    )


def run(args: argparse.Namespace) -> int:
    """``dreps-gym tune``: add ``--trials`` trials to the study, write the best row, print a summary."""
    settings = _settings(args)
    optuna = _optuna()
    name = args.study or f"{args.env}-{args.strategy}"
    args.out = args.out or Path("runs") / "tune" / name.replace("/", "_")
    args.out.mkdir(parents=True, exist_ok=True)
    args.storage = args.storage or f"sqlite:///{args.out / 'study.db'}"
    storage = make_storage(args.storage)
    sampler = optuna.samplers.TPESampler(seed=args.seed)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=0)
    study = optuna.create_study(
        study_name=name, storage=storage, sampler=sampler, pruner=pruner, direction="maximize",
        load_if_exists=True,
    )  # fmt: skip
    check_settings(study, settings)
    objective = Objective(args.env, args.strategy, args.budget, args.hyperparams, args.final_episodes)
    study.optimize(objective, n_trials=args.trials, n_jobs=args.n_jobs, callbacks=[_print_trial])
    return _report(study, args, name)


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    """The study's settings from the command, each checked (one clear line for a bad one)."""
    from trainers.arguments import canonical_name

    args.strategy = canonical_name(args.strategy)
    if args.strategy not in SEARCH_SPACE:
        known = ", ".join(SEARCH_SPACE)
        raise ValueError(f"--strategy: {args.strategy!r} has no search space; choose from {known}")
    from envs.evaluation import N_FINAL_EPISODES

    args.final_episodes = N_FINAL_EPISODES if args.final_episodes is None else args.final_episodes
    for option, value, minimum in (("--trials", args.trials, 1), ("--budget", args.budget, 1),
                                   ("--n-jobs", args.n_jobs, 1), ("--seed", args.seed, 0),
                                   ("--final-episodes", args.final_episodes, 1)):  # fmt: skip
        if value < minimum:
            raise ValueError(f"{option}: must be >= {minimum}, got {value}")
    if args.final_episodes > MAX_FINAL_EPISODES:
        raise ValueError(f"--final-episodes: at most {MAX_FINAL_EPISODES:,}, got {args.final_episodes}")
    if args.n_jobs > MAX_JOBS:
        raise ValueError(f"--n-jobs: at most {MAX_JOBS} trials at once, got {args.n_jobs}")
    from trainers.experiments.zoo import check_step_env

    check_step_env(args.env)
    check_space(args.strategy, SEARCH_SPACE[args.strategy])
    space = space_text(args.strategy)
    return {"env": args.env, "budget": args.budget, "strategy": args.strategy, "space": space,
            "final_episodes": args.final_episodes}  # fmt: skip


def _optuna() -> Any:
    from dreps_gym.extras import require

    optuna = require("optuna", "tune (hyperparameter studies)")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


# ---------------------------------------------------------------------------------------------- the space
def check_space(strategy: str, space: Mapping[str, tuple[Any, ...]]) -> None:
    """Every parameter of ``space`` is one the strategy (or the run) takes, with a well-formed range."""
    accepted = _accepted(strategy)
    for name, spec in space.items():
        if name not in _DERIVED and name not in accepted:
            raise ValueError(
                f"search space of {strategy}: {name!r} is not a parameter of {strategy} "
                f"(it takes {', '.join(sorted(accepted))})"
            )
        _check_range(f"search space of {strategy}: {name}", spec)


def _check_range(where: str, spec: tuple[Any, ...]) -> None:
    kind = spec[0] if spec else None
    if kind not in ("log", "int", "choice") or (kind == "choice" and len(spec) < 2):
        raise ValueError(f"{where}: {spec!r}: the kind must be log, int or choice (with values)")
    floor = 0 if kind == "int" else math.ulp(0)  # a log scale starts above 0
    if kind != "choice" and (len(spec) != 3 or not floor <= spec[1] <= spec[2]):
        bound = "0 <= low <= high" if kind == "int" else "0 < low <= high"
        raise ValueError(f"{where}: {spec!r} must be ({kind}, low, high) with {bound}")


def _accepted(strategy: str) -> set[str]:
    if strategy == "ars":  # an SB3 agent: the keywords of sb3-contrib's ARS
        import inspect

        from dreps_gym.extras import require

        ars = require("sb3_contrib", "tune --strategy ars (sb3-contrib's ARS)").ARS
        return set(inspect.signature(ars).parameters) - {"policy", "env"}
    from trainers.strategies import STRATEGIES

    if strategy not in STRATEGIES:
        raise ValueError(f"search space names {strategy!r}, which is not a registered strategy")
    return set(getattr(STRATEGIES[strategy], "defaults", {}))


def space_text(strategy: str) -> str:
    """The search space as one line of text, as the study stores it (a changed space is refused)."""
    return "; ".join(f"{name} {list(spec)}" for name, spec in SEARCH_SPACE[strategy].items())


def suggest(trial: Any, strategy: str) -> dict[str, Any]:
    """The trial's values of the strategy's search space, as Optuna names them."""
    values: dict[str, Any] = {}
    for name, (kind, *bounds) in SEARCH_SPACE[strategy].items():
        if kind == "log":
            values[name] = trial.suggest_float(name, bounds[0], bounds[1], log=True)
        elif kind == "int":
            high = min(bounds[1], values["n_delta"]) if name == "n_top" else bounds[1]
            values[name] = trial.suggest_int(name, bounds[0], high)
        else:
            values[name] = trial.suggest_categorical(name, list(bounds))
    return values


def overrides(strategy: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """A trial's values as ``train --env --params`` entries: ``n_reuse = F·N``, restarts as a count."""
    params = dict(values)
    if "reuse_factor" in params:
        params["n_reuse"] = int(params.pop("reuse_factor")) * int(params["n_rollouts"])
    if "restarts" in params:
        params["restarts"] = RESTARTS_ON if params["restarts"] else 0
    return params


# ---------------------------------------------------------------------------------------------- a trial
def evaluation_score(model: Any, n_episodes: int) -> float:
    """The mean return of ``model``'s policy mean over ``n_episodes`` evaluation episodes.

    The project's evaluation protocol (``envs.evaluation``): episodes on seeds training never draws, the
    observation normaliser frozen, the training stream untouched; the seeds are those of
    :data:`TUNE_EVAL_SEED`, the same for every trial.
    """
    from envs.evaluation import evaluate_theta

    wrapper = model.get_env().envs[0].unwrapped
    return evaluate_theta(wrapper, model.strategy.mean, n_episodes, TUNE_EVAL_SEED).mean


class Objective:
    """One trial: train with the trial's values in :data:`REPORTS` chunks, report each score, prune."""

    def __init__(self, env_id: str, strategy: str, budget: int, table: Path | None, final: int) -> None:
        self.env_id, self.strategy, self.budget, self.table = env_id, strategy, budget, table
        self.final_episodes = final

    def config(self, values: Mapping[str, Any]) -> dict[str, Any]:
        from trainers.experiments.zoo import zoo_config

        params = overrides(self.strategy, values)
        return zoo_config(self.env_id, self.strategy, self.budget, params, self.table)[0]

    def __call__(self, trial: Any) -> float:
        from envs.evaluation import N_EVAL_EPISODES

        config = self.config(suggest(trial, self.strategy))
        if self.strategy == "ars":
            return self._ars(trial, config)
        from trainers.experiments.jobs import make_trainer

        model = make_trainer(config, self.strategy, trial.number, tensorboard_log=None, verbose=0)
        try:
            score = math.nan
            for k in range(1, REPORTS + 1):
                target = math.ceil(self.budget * k / REPORTS)
                learned = model.num_timesteps < target  # else a batch larger than a chunk went past it
                if learned:
                    model.learn(target - model.num_timesteps, reset_num_timesteps=model.num_timesteps == 0)
                if k == REPORTS:
                    score = evaluation_score(model, self.final_episodes)
                elif learned:
                    score = evaluation_score(model, N_EVAL_EPISODES)  # the protocol's during training
                self._report(trial, score, k)
            return score
        finally:
            model.get_env().close()

    def _ars(self, trial: Any, config: dict[str, Any]) -> float:
        """ARS (an SB3 agent): one whole run, scored by the run's own evaluations (the protocol's, on
        the seeds of its run seed); they are reported afterwards, so the pruner learns from them, and
        the last, over the final episodes, is the objective."""
        from trainers.experiments.jobs import JobOptions, run_job

        config["evaluation"] = {**config["evaluation"], "final_episodes": self.final_episodes}
        result = run_job(config, "ars", trial.number, None, JobOptions(total_timesteps=self.budget))
        scores = [result.evaluations[k][0] for k in sorted(result.evaluations)]
        if not scores:
            raise ValueError(f"ars on {self.env_id}: the run reported no evaluation")
        points = [scores[math.ceil((len(scores) - 1) * k / REPORTS)] for k in range(1, REPORTS + 1)]
        for k, score in enumerate(points, start=1):
            trial.report(float(score), k)
        return float(points[-1])

    @staticmethod
    def _report(trial: Any, score: float, step: int) -> None:
        """Report the score at point ``step`` of :data:`REPORTS` (the same points in every trial, whatever
        its batch size, so the median pruner compares like with like); stop the trial if it says so."""
        import optuna

        trial.report(score, step)
        if trial.should_prune():
            raise optuna.TrialPruned(f"pruned at point {step} of {REPORTS} with {score:.6g}")


# ---------------------------------------------------------------------------------------------- storage
def make_storage(url: str) -> Any:
    """The Optuna storage of ``url``: ``journal:PATH`` or a ``.log`` path is a journal file, anything else
    an RDB URL (an SQLite file gets a 60 s lock timeout, so concurrent processes wait for each other).
    A malformed or unreachable URL is one ``ValueError``."""
    optuna = _optuna()
    if url.startswith("journal:") or (url.endswith(".log") and "://" not in url):
        path = Path(url.removeprefix("journal:"))
        if not path.parent.is_dir():
            raise ValueError(f"--storage: {url}: the folder {path.parent} does not exist")
        try:
            return optuna.storages.JournalStorage(_journal_backend(optuna, str(path)))
        except OSError as err:
            raise ValueError(f"--storage: cannot open {url}: {err}") from None
    if "://" not in url:
        raise ValueError(
            f"--storage: {url!r} is neither an RDB URL (sqlite:///FILE, postgresql://...) nor journal:PATH"
        )
    from sqlalchemy.exc import SQLAlchemyError

    engine = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else None
    for attempt in range(3):
        try:
            return optuna.storages.RDBStorage(
                url, engine_kwargs=engine, heartbeat_interval=HEARTBEAT_SECONDS, grace_period=GRACE_SECONDS
            )
        except (SQLAlchemyError, ValueError, ImportError) as err:
            # another process creating the tables in the same instant: on the next attempt they exist
            if "already exists" not in str(err) or attempt == 2:
                first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                raise ValueError(f"--storage: cannot open {url}: {first}") from None
    return None  # not reached: the last attempt returns or raises


def _journal_backend(optuna: Any, path: str) -> Any:
    """Optuna's journal file (``JournalFileBackend`` from 4.0, ``JournalFileStorage`` before)."""
    journal = getattr(optuna.storages, "journal", None)
    backend = getattr(journal, "JournalFileBackend", None) if journal is not None else None
    return backend(path) if backend is not None else optuna.storages.JournalFileStorage(path)


def check_settings(study: Any, settings: Mapping[str, Any]) -> None:
    """Store the settings in a new study; refuse a command whose settings differ from an existing one's."""
    stored = study.user_attrs
    if not stored:
        for key, value in settings.items():
            study.set_user_attr(key, value)
        return
    for key, value in settings.items():
        if key in stored and stored[key] != value:
            raise ValueError(
                f"study {study.study_name!r} was made with {key} {stored[key]!r}; this command has {value!r} "
                "(use another --study or the same settings)"
            )


# ---------------------------------------------------------------------------------------------- output
def _print_trial(study: Any, trial: Any) -> None:
    value = "" if trial.value is None else f" {trial.value:.6g}"
    print(f"trial {trial.number}: {trial.state.name.lower()}{value} {trial.params}", flush=True)


def best_row(
    env_id: str, strategy: str, budget: int, values: Mapping[str, Any], table: Path | None
) -> dict[str, Any]:
    """The per-env table's row for ``env_id`` with the best trial's values in it (``train --env`` reads it):
    ``init_std`` and ``n_rollouts`` as shared keys, the rest in the strategy's own section."""
    from trainers.experiments.zoo import SECTIONS, fallback_row, load_table

    rows = load_table(table)
    row = dict(rows[env_id]) if env_id in rows else fallback_row(env_id)
    params = overrides(strategy, values)
    section = dict(row.get(strategy) or {})
    for key, value in params.items():
        if key in ("init_std", "n_rollouts"):
            row[key] = value
        else:
            section[key] = value
    row[strategy] = section
    row["episodes"] = budget
    return {k: v for k, v in row.items() if k not in SECTIONS or k == strategy}


def _report(study: Any, args: argparse.Namespace, name: str) -> int:
    import yaml

    from trainers.experiments.zoo import load_table

    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    states = [t.state.name for t in study.trials]
    counts = {state: states.count(state) for state in ("COMPLETE", "PRUNED", "FAIL", "RUNNING")}
    print(f"study {name}: " + ", ".join(f"{n} {s.lower()}" for s, n in counts.items()))
    if not complete:
        print("no complete trial yet: no hyperparams row written", file=sys.stderr)
        return 0
    best = study.best_trial
    row = best_row(args.env, args.strategy, args.budget, best.params, args.hyperparams)
    path = args.out / "hyperparams.yml"
    scored = "its run's evaluation seeds" if args.strategy == "ars" else "the evaluation seeds"
    header = (
        f"# Best trial {best.number} of study {name} ({best.value:.6g} on {scored}), written by "
        f"dreps-gym tune.\n# python -m dreps_gym train --env {args.env} --strategy {args.strategy} "
        f"--hyperparams {path}\n"
    )
    path.write_text(header + yaml.safe_dump({args.env: row}, sort_keys=False), encoding="utf-8")
    load_table(path)  # the row is checked as train --env will check it
    print(f"best trial {best.number}: {best.value:.6g} {best.params}; wrote {path}")
    print(f"dashboard: optuna-dashboard {args.storage}")
    return 0
