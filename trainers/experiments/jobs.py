"""One run of a config: a (strategy, seed) job as the comparison runner's workers and ``train`` run it.

A job trains one strategy of a validated config (an :class:`trainers.trainer.EpisodicTrainer`, or an SB3
agent through :mod:`trainers.experiments.baselines`) and returns its learning curve: the reward of the
policy mean after each update, update 0 being the initial mean, with the underlying env steps and the wall
time per point. Module-level functions only, so that worker processes can import them.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trainers.experiments.config import evaluation_plan, load_plugin_modules
from trainers.experiments.plotting import Curve, Panel, plot_panels

CSV_COLUMNS = (
    "strategy", "seed", "update", "rollouts", "reward", "env_steps", "wall_time",
    "eval_mean", "eval_std", "eval_episodes", "best_sample",
)  # fmt: skip
#: The score columns: filled where the policy mean was evaluated (step envs), empty elsewhere.
EVAL_COLUMNS = CSV_COLUMNS[7:10]
#: The best return among the ``rollouts`` θ sampled so far (-inf at update 0); empty for SB3 agents,
#: whose candidates' returns no callback sees.
BEST_COLUMN = CSV_COLUMNS[10]
#: The columns of a curves.csv written before ``best_sample`` existed (``--resume`` upgrades one).
PREVIOUS_COLUMNS = CSV_COLUMNS[:10]
_CURVE_COLUMNS = CSV_COLUMNS[2:7]
#: TensorBoard points per run, for ``train`` and ``compare`` alike: a point every ⌈updates / TB_POINTS⌉
#: updates, plus the first and the last. Each dump flushes the event file (1–3 ms), which over the
#: thousands of short runs of a comparison would cost more than the updates; curves.csv has every update.
TB_POINTS = 20


def tb_log_interval(updates: int) -> int:
    """Updates between TensorBoard points of a run of ``updates`` updates (about :data:`TB_POINTS`)."""
    return max(1, math.ceil(updates / TB_POINTS))


@dataclass
class RunResult:
    """One (strategy, seed) run: its learning curve and wall time."""

    strategy: str
    seed: int
    curve: list[tuple[int, float]]  # (rollouts so far, reward of the policy mean)
    wall_seconds: float
    env_steps: list[int] = field(default_factory=list)  # per curve point, cumulative
    wall_times: list[float] = field(default_factory=list)  # per curve point, seconds since the start
    extra: dict[str, Any] = field(default_factory=dict)
    #: rollouts -> (mean, sd, episodes) of the evaluation of the policy mean at that curve point
    evaluations: dict[int, tuple[float, float, int]] = field(default_factory=dict)
    #: per curve point, the best sampled return so far (empty: not observed, as for SB3 agents)
    best_samples: list[float] = field(default_factory=list)

    @property
    def final_reward(self) -> float:
        return self.curve[-1][1] if self.curve else math.nan

    def to_curve(self) -> Curve:
        """The columns of this run's ``curves.csv`` rows, for the figures (NaN where not evaluated)."""
        rows = np.array(
            [[np.nan if cell == "" else float(cell) for cell in row[2:]] for row in curve_rows(self)],
            dtype=np.float64,
        ).reshape(-1, len(CSV_COLUMNS) - 2)
        columns = dict(zip(CSV_COLUMNS[2:], rows.T, strict=True))
        if not self.evaluations:
            columns = {key: value for key, value in columns.items() if key not in EVAL_COLUMNS}
        if not self.best_samples:
            del columns[BEST_COLUMN]
        return Curve(self.strategy, self.seed, columns)

    def rollouts_to(self, threshold: float | None) -> float:
        """Rollouts until the reward of the mean first reaches ``threshold`` (inf if never)."""
        return rollouts_to([r for r, _ in self.curve], [v for _, v in self.curve], threshold)


def rollouts_to(rollouts: Sequence[float], rewards: Sequence[float], threshold: float | None) -> float:
    """Rollouts until ``rewards`` first reach ``threshold`` (inf if never or no threshold)."""
    if threshold is None:
        return math.inf
    return next(
        (float(r) for r, value in zip(rollouts, rewards, strict=True) if value >= threshold), math.inf
    )


@dataclass
class JobOptions:
    """How one job trains: ``compare`` uses the defaults, ``train`` sets budget, output, verbosity and
    the policy images (a comparison's thousands of runs draw none)."""

    total_timesteps: int | None = None  # None: n_rollouts × updates of the config
    n_envs: int = 1
    verbose: int = 0
    progress_bar: bool = False
    save_model: bool = False  # save model.zip into the run's TensorBoard folder
    image_interval: int = 0  # train/policy_image every this many updates (2-D tasks; 0: none)
    rollout_backend: str = "local"  # where a batch's rollouts run (the trainer's rollout_backend)
    rollout_workers: int | None = None
    rollout_timeout: float | None = None  # seconds per θ on a worker (None: the trainer's default)


def warm_up() -> None:
    """Import what a job needs, so a worker's start-up is not charged to its first run's wall time."""
    import stable_baselines3  # noqa: F401

    with contextlib.suppress(ImportError):  # CMA-ES imports it at its first ask: seconds, under load
        import cma  # noqa: F401

    import trainers.experiments.baselines
    import trainers.trainer  # noqa: F401


def run_job(
    config: Mapping[str, Any],
    strategy: str,
    seed: int,
    tb_dir: str | None,
    options: JobOptions | None = None,
) -> RunResult:
    """Train ``strategy`` on the config's env with ``seed`` (in a worker process, or in-process for train)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    options = options or JobOptions()
    load_plugin_modules(config.get("plugins", ()))
    warm_up()
    from trainers.experiments.baselines import SB3_AGENTS

    job = _Job(config, strategy, seed, tb_dir, dict(config["strategies"].get(strategy, {})), options)
    started = time.perf_counter()
    result = _train_sb3(job) if strategy in SB3_AGENTS else _train_episodic(job)
    result.wall_seconds = time.perf_counter() - started
    return result


@dataclass
class _Job:
    config: Mapping[str, Any]
    strategy: str
    seed: int
    tb_dir: str | None
    params: dict[str, Any]
    options: JobOptions

    def fields(self) -> tuple[Mapping[str, Any], str, int, str | None, dict[str, Any], JobOptions]:
        return self.config, self.strategy, self.seed, self.tb_dir, self.params, self.options


def _trace_callback(n_rollouts: int, first_dump: bool) -> Any:
    """An SB3 callback tracing env steps and wall time per batch, and logging the first and last update.

    ``_on_rollout_end`` of the EpisodicTrainer sees the update just recorded; SB3 agents record theirs
    after it, so their first update reaches TensorBoard at the next batch and the last at training end.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class Trace(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.env_steps, self.started = 0, time.perf_counter()
            self.points: dict[int, tuple[int, float]] = {0: (0, 0.0)}
            self._dumped_first = not first_dump

        def _on_training_start(self) -> None:
            self.started = time.perf_counter()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos") or ():
                self.env_steps += int(info.get("env_steps", 1))
            if self.num_timesteps % n_rollouts == 0:
                self.points[self.num_timesteps] = (self.env_steps, self.elapsed())
            return True

        def elapsed(self) -> float:
            return time.perf_counter() - self.started

        def _on_rollout_end(self) -> None:
            if not self._dumped_first and self.logger.name_to_value:
                self.logger.dump(step=self.num_timesteps)
                self._dumped_first = True

        def _on_training_end(self) -> None:
            if self.logger.name_to_value:  # the tail learn() left unlogged
                self.logger.dump(step=self.num_timesteps)

    return Trace()


def _run_dir(model: Any) -> Path | None:
    folder = model.logger.get_dir()
    return Path(folder) if folder else None


def make_trainer(config: Mapping[str, Any], strategy: str, seed: int, **settings: Any) -> Any:
    """The ``EpisodicTrainer`` of one (strategy, seed) run of a validated config; ``settings`` are the
    trainer's own keywords (``tensorboard_log``, ``verbose``, ``n_envs``, ...) and the strategy's
    parameters, overriding the config's."""
    from trainers.rollouts import importable_id
    from trainers.trainer import EpisodicTrainer

    return EpisodicTrainer(
        importable_id(config["env"]["id"]),
        strategy=strategy,
        n_rollouts=config["n_rollouts"],
        init_mean=config.get("init_mean"),
        init_std=config["init_std"],
        seed=seed,
        env_kwargs=config["env"]["kwargs"],
        **{"image_interval": 0, **config["strategies"].get(strategy, {}), **settings},
    )


def _train_episodic(job: _Job) -> RunResult:
    config, strategy, seed, tb_dir, params, options = job.fields()
    settings = {
        "tensorboard_log": tb_dir,
        "verbose": options.verbose,
        "n_envs": options.n_envs,
        "rollout_backend": options.rollout_backend,
        "rollout_workers": options.rollout_workers,
    }
    if options.rollout_timeout is not None:
        settings["rollout_timeout"] = options.rollout_timeout
    model = make_trainer(config, strategy, seed, image_interval=options.image_interval, **settings, **params)
    trace = _trace_callback(config["n_rollouts"], first_dump=True)
    evaluator = evaluation_callback(model, config)
    curve: list[tuple[int, float, int, float]] = []
    # rollouts, env steps and time when the policy that drew this batch came to be (the rollouts counted,
    # not derived from the batch size, which an IPOP restart changes during the update)
    previous: list[Any] = [0, 0, 0.0]
    best = _BestSample()

    def record(locals_: dict[str, Any]) -> None:
        # the reward of the mean of the policy that drew this batch, i.e. after the previous update
        curve.append((previous[0], float(locals_["policy_mean_reward"]), previous[1], previous[2]))
        previous[:] = [model.num_timesteps, trace.env_steps, trace.elapsed()]
        best.point(locals_["rewards"])

    interrupted = complete = False
    try:
        total = options.total_timesteps or config["n_rollouts"] * config["updates"]
        try:
            model.learn(
                total,
                callback=[trace, _FunctionOnRollout(record), *([evaluator] if evaluator else [])],
                log_interval=tb_log_interval(math.ceil(total / model.rollouts_per_update)),
                tb_log_name=f"{strategy}_seed{seed}",
                progress_bar=options.progress_bar,
            )
            curve.append((model.num_timesteps, model.policy_mean_reward(), trace.env_steps, trace.elapsed()))
            complete = True
            evaluations = final_evaluations(evaluator, config)
        except KeyboardInterrupt:
            interrupted = True
            if not complete:
                _close_interrupted_curve(model, curve, previous, options)
            evaluations = evaluations_of(evaluator)  # the scores taken so far
        run_dir = _run_dir(model)
        if options.save_model and curve:
            model.save((run_dir or Path(".")) / "model.zip")
    finally:
        model.logger.close()
        if model.get_env() is not None:
            model.get_env().close()
    result = _result(strategy, seed, curve, run_dir)
    result.evaluations = evaluations
    result.best_samples = best.points(len(curve))
    if interrupted:
        raise RunInterrupted(result if curve else None)
    return result


class _BestSample:
    """The best sampled return before each curve point: a point's policy drew the batch after it, so
    point k sees batches 0..k-1 (-inf at point 0), and a point after the last batch sees them all."""

    def __init__(self) -> None:
        self.best = -math.inf
        self.before: list[float] = []

    def point(self, rewards: Any) -> None:
        """A curve point was recorded for the batch ``rewards`` (which counts for the next point on)."""
        self.before.append(self.best)
        finite = np.asarray(rewards, dtype=np.float64)
        finite = finite[np.isfinite(finite)]
        if finite.size:
            self.best = max(self.best, float(finite.max()))

    def points(self, n_points: int) -> list[float]:
        """One value per curve point: the points closing the curve after the last batch see every batch."""
        return self.before[:n_points] + [self.best] * max(0, n_points - len(self.before))


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run: ``result`` holds the updates that finished (None when none did), and the
    model, when the job saves one, was saved as it stood after them."""

    def __init__(self, result: RunResult | None = None) -> None:
        super().__init__()
        self.result = result


def _close_interrupted_curve(
    model: Any, curve: list[tuple[int, float, int, float]], previous: list[Any], options: JobOptions
) -> None:
    """End the curve of an interrupted run at the policy of its last finished update.

    Each recorded point is the reward of the mean that drew a batch, so the last update's own policy is
    still unmeasured: it is measured now when the rollouts run in this process (an interrupted batch
    leaves nothing pending there); worker processes may be mid-batch, so there the curve ends one update
    earlier rather than trust them.
    """
    if curve and options.rollout_backend == "local" and options.n_envs == 1:
        curve.append((int(previous[0]), model.policy_mean_reward(), int(previous[1]), float(previous[2])))


def evaluation_callback(model: Any, config: Mapping[str, Any]) -> Any:
    """The :class:`trainers.callbacks.EvaluationCallback` of a run on a step env (None elsewhere: the
    project's parameter-space tasks are scored by their reward)."""
    from envs.evaluation import is_step_task
    from trainers.callbacks import EvaluationCallback

    batch_env = getattr(model, "_batch_env", None)
    if batch_env is None or not is_step_task(batch_env):
        return None
    plan = evaluation_plan(config)
    return EvaluationCallback(plan["every"], plan["n_episodes"], seed=model.seed)


def final_evaluations(evaluator: Any, config: Mapping[str, Any]) -> dict[int, tuple[float, float, int]]:
    """The run's scores by rollouts, the last one over ``evaluation.final_episodes`` episodes."""
    if evaluator is None:
        return {}
    final = evaluation_plan(config)["final_episodes"]
    if final:
        if evaluator.evaluations and evaluator.evaluations[-1][0] == evaluator.num_timesteps:
            evaluator.evaluations.pop()  # the last update's 10-episode score gives way to the final one
        evaluator.evaluate(final)
    return evaluations_of(evaluator)


def evaluations_of(evaluator: Any) -> dict[int, tuple[float, float, int]]:
    """The scores an evaluation callback has taken, by rollouts (none without one)."""
    if evaluator is None:
        return {}
    return {int(t): (e.mean, e.std, e.n_episodes) for t, e in evaluator.evaluations}


def _last(trace: Any, rollouts: int) -> int:
    """The traced point at or before ``rollouts`` (points exist at every multiple of n_rollouts)."""
    return max(k for k in trace.points if k <= rollouts)


def _FunctionOnRollout(function: Any) -> Any:  # noqa: N802  (a class factory, named like the class)
    """A callback calling ``function(locals)`` at every rollout end (SB3's ConvertCallback calls its
    function per step, before ``policy_mean_reward`` exists)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class OnRollout(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            function(self.locals)

    return OnRollout()


def _train_sb3(job: _Job) -> RunResult:
    """An SB3 agent on the same env and budget; update 0 is the shared initial policy mean's reward."""
    config, strategy, seed, tb_dir, params, options = job.fields()
    from trainers.experiments.baselines import train_agent

    if options.rollout_backend != "local":
        raise ValueError(f"rollout_backend={options.rollout_backend!r}: {strategy} trains in this process")

    n_rollouts = config["n_rollouts"]
    total = options.total_timesteps or n_rollouts * config["updates"]
    trace = _trace_callback(n_rollouts, first_dump=True)
    saver = _ModelSaver(options.save_model)
    from trainers.experiments.baselines import AgentRecord

    record = AgentRecord()
    points = train_agent(
        strategy,
        config["env"]["id"],
        config["env"]["kwargs"],
        n_rollouts,
        max(1, total // n_rollouts),
        seed,
        tb_dir,
        params,
        callback=[trace, saver],
        with_env_steps=True,
        evaluation=evaluation_plan(config),
        record=record,
    )
    points[0] = (0, initial_mean_reward(config), 0)
    seconds = record.seconds or [trace.points[_last(trace, r)][1] for r, _, _ in points]
    curve = [(r, value, steps, t) for (r, value, steps), t in zip(points, seconds, strict=True)]
    result = _result(strategy, seed, curve, saver.run_dir)
    result.evaluations = record.scores
    return result


def _ModelSaver(enabled: bool) -> Any:  # noqa: N802  (a class factory, named like the class)
    """Saves an SB3 agent as ``model.zip`` in its own TensorBoard run folder at training end."""
    from stable_baselines3.common.callbacks import BaseCallback

    class ModelSaver(BaseCallback):
        run_dir: Path | None = None

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.run_dir = _run_dir(self.model)
            if enabled:
                self.model.save((self.run_dir or Path(".")) / "model.zip")

    return ModelSaver()


def initial_mean_reward(config: Mapping[str, Any]) -> float:
    """The reward of the initial policy mean (``init_mean``, default 0): update 0 of every curve."""
    import gymnasium as gym

    from trainers.rollouts import importable_id

    env = gym.make(importable_id(config["env"]["id"]), **config["env"]["kwargs"])
    try:
        env.reset(seed=0)
        mean = np.broadcast_to(
            np.asarray(config.get("init_mean") or 0.0, dtype=np.float64), env.action_space.shape
        )
        return float(env.step(mean.copy())[1])
    finally:
        env.close()


def env_references(config: Mapping[str, Any]) -> dict[str, float]:
    """The reference rewards the env knows, for the figures: ``optimum`` (``optimum_reward``) and
    ``demonstration`` (minus ``demonstration_cost()``: the reward of the task's starting motion)."""
    import gymnasium as gym

    from trainers.rollouts import importable_id

    env = gym.make(importable_id(config["env"]["id"]), **config["env"]["kwargs"])
    try:
        values = {
            "optimum": getattr(env.unwrapped, "optimum_reward", None),
            "demonstration": getattr(env.unwrapped, "demonstration_cost", None),
        }
    finally:
        env.close()
    references = {}
    for name, value in values.items():
        value = value() if callable(value) else value
        if isinstance(value, (int, float)) and math.isfinite(value):
            references[name] = float(value) if name == "optimum" else -float(value)
    return references


def reference_record(config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``run.json`` entries of the references: ``optimum`` and the others under ``references``."""
    references = env_references(config)
    return {"optimum": references.pop("optimum", None), "references": references}


def panel_of(title: str, curves: list[Curve], meta: Mapping[str, Any]) -> Panel:
    """The figure panel of a run folder's curves and its ``run.json`` (threshold and references)."""
    references = {str(k): float(v) for k, v in (meta.get("references") or {}).items()}
    return Panel(title, curves, meta.get("threshold"), meta.get("optimum"), references=references)


def read_run_folder(folder: Path) -> tuple[list[Curve], dict[str, Any]]:
    """The curves and ``run.json`` of any run folder: a comparison's, one ``train`` run's, or a folder
    holding several (``train``'s ``OUT/<config>/``: the runs of its subfolders, pooled). A folder whose
    curves.csv files hold no run is refused: there is nothing to draw."""
    from trainers.experiments.folders import read_run_json
    from trainers.experiments.plotting import read_curves

    files = (
        [folder / "curves.csv"] if (folder / "curves.csv").is_file() else sorted(folder.rglob("curves.csv"))
    )
    if not files:
        raise ValueError(
            f"plot: no curves.csv in {folder} or its subfolders (a compare or train output folder)"
        )
    meta_path = files[0].parent / "run.json"
    meta = read_run_json(meta_path) if meta_path.is_file() else {}
    curves = [curve for file in files for curve in read_curves(file)]
    if not curves:
        shown = files[0] if len(files) == 1 else f"the {len(files)} curves.csv files of {folder}"
        raise ValueError(f"plot: {shown} holds no run (a header and no rows)")
    return curves, meta


def write_run_folder(config: Mapping[str, Any], result: RunResult, run_dir: Path) -> None:
    """``train``'s outputs beside model.zip: ``curves.csv`` and ``run.json`` as a comparison writes them
    (so ``plot`` re-draws any run folder) and ``curve.png`` with the optimum and demonstration lines."""
    from trainers.experiments.folders import write_run_json

    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "curves.csv").unlink(missing_ok=True)
    append_curve(run_dir / "curves.csv", result)
    meta = {"name": config["name"], "threshold": config.get("threshold"), **reference_record(config)}
    write_run_json(run_dir / "run.json", meta)
    title = f"{config['name']}: {result.strategy}, seed {result.seed}"
    plot_panels([panel_of(title, [result.to_curve()], meta)], run_dir / "curve.png", stat="seeds")


def _result(
    strategy: str, seed: int, curve: list[tuple[int, float, int, float]], run_dir: Path | None
) -> RunResult:
    return RunResult(
        strategy,
        seed,
        [(int(r), float(v)) for r, v, _, _ in curve],
        wall_seconds=curve[-1][3] if curve else 0.0,
        env_steps=[int(s) for _, _, s, _ in curve],
        wall_times=[float(t) for _, _, _, t in curve],
        extra={"run_dir": str(run_dir) if run_dir else None},
    )


def append_curve(path: Path, result: RunResult) -> None:
    """Append one run's rows to a ``curves.csv`` in one locked write, the header first when the file is
    new: the one writer of the format (``compare``, ``train`` and the benchmark scripts call it)."""
    from trainers.experiments.folders import append_rows

    append_rows(path, curve_rows(result), header=CSV_COLUMNS)


def curve_rows(result: RunResult) -> list[list[Any]]:
    """One run's ``curves.csv`` rows, in :data:`CSV_COLUMNS` order."""
    steps = result.env_steps or [r for r, _ in result.curve]
    times = result.wall_times or [math.nan] * len(result.curve)
    bests: list[float | None] = [*result.best_samples] or [None] * len(result.curve)
    return [
        [result.strategy, result.seed, update, rollouts, f"{reward:.10g}", step, f"{wall:.4f}",
         *_eval_cells(result.evaluations.get(int(rollouts))), "" if best is None else f"{best:.10g}"]
        for update, ((rollouts, reward), step, wall, best) in enumerate(
            zip(result.curve, steps, times, bests, strict=True)
        )
    ]  # fmt: skip


def _eval_cells(evaluation: tuple[float, float, int] | None) -> list[str]:
    if evaluation is None:
        return ["", "", ""]
    mean, std, episodes = evaluation
    return [f"{mean:.10g}", f"{std:.6g}", str(int(episodes))]
