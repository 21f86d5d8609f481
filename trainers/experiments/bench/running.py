"""The fixed-target harness (``docs/benchmarks.md``): runtimes to reward targets, ERT, runtime ECDFs.

Each job runs one strategy's ask/tell loop directly on a batched reward function (no trainer, no env
wrappers) for one seed, until the rollout budget is spent, the strategy stops itself (pycma's
``stopped``) or its distribution collapses. After every update it records

- the reward of the policy **mean** (what the method returns; what methods are ranked on), and
- the best sample so far (what random search returns).

**Which evaluations are charged.** Only the rollouts a strategy asks for. The mean's evaluation after each
update is free, for every strategy alike: it is a measurement, not part of the search, and charging it
would add one rollout per update, i.e. penalise small populations (pycma's default 6 in 2-D: +17 %) and
the REPS family's N = 10 against large N. COCO, which charges every evaluation, sees only the asked
samples (see :mod:`trainers.experiments.bench.bbob`), so its data are the best-sample-so-far ones.

**Targets.** A target is a reward level; a run reaches it at the first update where the measured reward
is ≥ the level, and its runtime is the number of rollouts charged by then. Precision targets (default
5 %, 1 %, 0.1 %, 0.01 %) sit that fraction of the range ``f* − f(initial mean)`` below the optimum f*;
problems whose optimum is unknown bring their own levels (bottles: success; circle: cost fractions of
the demonstration's), and BBOB adds COCO's Δf targets.

**ERT** (expected running time, COCO): rollouts spent by all runs, successful ones counted up to their
hit and the others in full (a run that stopped early is charged what it spent), divided by the number of
successes; ∞ without success. **Runtime ECDF**: the fraction of (problem, target, seed) triples reached
within x rollouts per dimension.

**Premature collapse**: the distribution's largest standard deviation fell below
``COLLAPSE_RATIO`` × its initial one before the mean reached the finest target. Such a run can no
longer move; it is stopped there (unless it is an IPOP strategy with restarts left: its own stop test
restarts it). The share of updates per KL-guard rung (``info["guard"]``) is counted.

Outputs of :func:`run_benchmark` in ``out``: ``runs.jsonl`` (one line per finished run, appended as runs
finish; ``resume=True`` skips the runs already there), ``results.csv`` (one row per run and target),
``ert.md``, ``ecdf.png`` (+ one per group), ``curves.csv`` (every update of every run) and ``tb/``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dreps_gym import Gaussian
from trainers.experiments.bench.config import default_popsize, job_list, normalise_config
from trainers.experiments.bench.problems import Problem, local_problem, problem_name
from trainers.experiments.bench.records import (
    COLLAPSE_RATIO,
    CURVE_COLUMNS,
    RunCurve,
    RunRecord,
    append_record,
    load_records,
)
from trainers.experiments.bench.reports import write_outputs
from trainers.strategies import STRATEGIES, make_strategy
from trainers.strategies.base import largest_std


def build_problem(
    spec: Mapping[str, Any], seed: int = 0, workdir: str | None = None, algorithm: str = "solver"
) -> Problem:
    """The problem of a spec (``{"kind": "multimodal", "dim": 5, "n_optima": 3}``, ``{"kind": "bbob",
    "function": 3, "dim": 5}``, ...). ``seed``, ``workdir`` and ``algorithm`` matter only for BBOB: the
    instance, where COCO's ``exdata/`` goes, and the name of its data folder."""
    if spec.get("kind") == "bbob":
        from trainers.experiments.bench.bbob import bbob_problem

        return bbob_problem(spec, seed, workdir, algorithm)
    return local_problem(spec)


def _batch_size(spec: Mapping[str, Any], dim: int) -> int:
    n = spec.get("n", 20)
    return default_popsize(dim) if n == "default" else int(n)


def _make(spec: Mapping[str, Any], problem: Problem, seed: int, n: int) -> Any:
    """The spec's strategy; one whose population is a parameter (``popsize``, a CMA-ES's: it is fixed
    when the strategy is built) gets the spec's ``n`` as its population, unless it restarts (IPOP
    starts from the strategy's default population)."""
    params = dict(spec.get("params", {}))
    defaults = getattr(STRATEGIES.get(str(spec["strategy"]).lower()), "defaults", {})
    if "popsize" in defaults and params.get("restarts") is None:
        params.setdefault("popsize", n)
    cov = problem.init_std**2 * np.eye(problem.dim)
    return make_strategy(spec["strategy"], problem.init_mean, cov, seed=seed, **params)


def run_one(
    problem: Problem, spec: Mapping[str, Any], label: str, seed: int, budget: int
) -> tuple[RunRecord, RunCurve]:
    """One seeded run of strategy ``spec`` on ``problem`` until the budget, its stop or collapse."""
    started, cpu_started = time.perf_counter(), time.process_time()
    n = _batch_size(spec, problem.dim)
    strategy = _make(spec, problem, seed, n)
    levels = np.array([t.level for t in problem.targets])
    record = RunRecord(problem.name, problem.group, problem.dim, label, seed, budget)
    record.targets = [(t.label, t.level) for t in problem.targets]
    record.hits_mean, record.hits_best = [None] * len(levels), [None] * len(levels)
    curve = RunCurve()
    record.initial_reward = mean_reward = problem.evaluate_mean(strategy.mean)
    initial_std = _largest_std(strategy)
    _mark_hits(record.hits_mean, levels, mean_reward, 0)
    curve.add(0, 0, mean_reward, -math.inf, initial_std)
    while True:
        size = int(getattr(strategy, "batch_size", None) or n)
        if getattr(strategy, "stopped", False):
            record.stop = "stopped"
            break
        if record.spent + size > budget:
            break
        try:
            thetas = strategy.ask(size)
            rewards = problem.reward(thetas)
            info = strategy.tell(thetas, rewards)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
            # a failing update ends this run, not the benchmark; the batch it drew is charged
            record.stop = f"error: {type(err).__name__}: {err}"[:200]
            record.spent += size
            break
        record.spent += size
        record.best_reward = max(record.best_reward, float(np.max(rewards)))
        record.updates += 1
        guard = str(info.get("guard", "none"))
        record.guards[guard] = record.guards.get(guard, 0) + 1
        mean_reward = (
            problem.evaluate_mean(strategy.mean) if np.all(np.isfinite(strategy.mean)) else -math.inf
        )
        _mark_hits(record.hits_mean, levels, mean_reward, record.spent)
        _mark_hits(record.hits_best, levels, record.best_reward, record.spent)
        std = _largest_std(strategy)
        curve.add(record.updates, record.spent, mean_reward, record.best_reward, std)
        if not math.isfinite(std):
            record.stop = "diverged"
            break
        if all(h is not None for h in record.hits_mean + record.hits_best):
            record.stop = "solved"
            break
        # a strategy with restarts left is ended by its own stop test, not by the collapse rule (pycma's
        # tolx fires far below COLLAPSE_RATIO; ending the run there would deny the restarts it has)
        if std < COLLAPSE_RATIO * initial_std and not getattr(strategy, "restarts_left", 0):
            record.stop = "collapsed"
            record.collapsed = record.hits_mean[-1] is None
            break
    record.final_mean_reward = mean_reward
    record.wall_seconds = time.perf_counter() - started
    record.cpu_seconds = time.process_time() - cpu_started
    return record, curve


def _largest_std(strategy: Any) -> float:
    """The search distribution's largest std: O(D) for a diagonal policy (no D × D eigenproblem per
    update at D = 300), NaN when a strategy's covariance holds inf/NaN."""
    policy = getattr(strategy, "policy", None)
    if isinstance(policy, Gaussian):
        return policy.largest_std
    return largest_std(strategy.cov)


def _mark_hits(hits: list[int | None], levels: np.ndarray, reward: float, spent: int) -> None:
    for i, level in enumerate(levels):
        if hits[i] is None and reward >= level:
            hits[i] = spent


def _pool_job(
    problem_spec: Mapping[str, Any],
    label: str,
    seed: int,
    strategy_spec: Mapping[str, Any],
    budget_per_dim: float,
    out: str,
    tensorboard: bool,
) -> tuple[RunRecord, list[tuple[int, int, float, float, float]]]:
    """:func:`run_job` with the pool's argument order (label and seed second and third, as its failure
    records read them)."""
    return run_job(problem_spec, strategy_spec, label, seed, budget_per_dim, out, tensorboard)


def run_job(
    problem_spec: Mapping[str, Any],
    strategy_spec: Mapping[str, Any],
    label: str,
    seed: int,
    budget_per_dim: float,
    out: str,
    tensorboard: bool,
) -> tuple[RunRecord, list[tuple[int, int, float, float, float]]]:
    """A worker's job: build the problem (seeded: BBOB instance), run, write TensorBoard, return the run.

    loky's workers run single-threaded BLAS (joblib sets it); tiny solves are far slower otherwise."""
    problem = build_problem(problem_spec, seed, out, label)
    try:
        budget = int(problem_spec.get("budget") or round(budget_per_dim * problem.dim))
        record, curve = run_one(problem, strategy_spec, label, seed, budget)
    finally:
        if problem.close is not None:
            problem.close()
    if tensorboard:
        _write_tensorboard(Path(out) / "tb" / f"{record.problem}" / f"{label}_seed{seed}", curve)
    return record, curve.rows


def _write_tensorboard(log_dir: Path, curve: RunCurve) -> None:
    """One scalar per update against rollouts: ``bench/mean_reward``, ``bench/best_reward``, ``max_std``."""
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(log_dir))
    for _, spent, mean, best, std in curve.rows:
        writer.add_scalar("bench/mean_reward", mean, spent)
        if math.isfinite(best):
            writer.add_scalar("bench/best_reward", best, spent)
        writer.add_scalar("bench/max_std", std, spent)
    writer.close()


def run_benchmark(
    config: Mapping[str, Any],
    out: str | Path,
    jobs: int = 2,
    backend: str = "loky",
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool = True,
) -> list[RunRecord]:
    """Run every (problem, strategy, seed) of ``config`` and write the outputs into ``out``.

    ``config``: ``problems`` (list of specs), ``strategies`` (label → ``{strategy, n, params}``, or
    ``"standard"``), ``seeds`` (an int: 0..k−1, or a list), ``budget_per_dim`` (rollouts per dimension),
    optional ``groups`` (name → problem names), ``merged_groups`` (name → group names, their union),
    ``ratios`` (ERT ratios written to ``ratios.md``, see :func:`ratio_markdown`),
    ``headline_targets``/``headline_groups`` (the targets and the group columns of ``headline.md``;
    default 1 % and 0.1 %, every group and problem), ``table_targets``/``ecdf_targets`` (target labels
    shown in ert.md / counted in the ECDFs; default all), ``bbob`` (``functions``, ``dimensions``,
    ``instances``: COCO problems added to ``problems``) and ``name``. A problem spec may override
    ``seeds``, ``strategies`` (labels), ``budget_per_dim`` or give an absolute ``budget``.
    """
    from trainers.experiments.folders import output_folder
    from trainers.experiments.pools import JobFailure, make_pool, progress_bar

    out = output_folder(out, "out")
    config = normalise_config(config)
    store = out / "runs.jsonl"
    done = load_records(store) if resume else []
    if not resume or not store.exists():
        store.write_text("", encoding="utf-8")
        (out / "curves.csv").write_text(",".join(CURVE_COLUMNS) + "\n", encoding="utf-8")
    done_keys = {r.key for r in done}
    tasks = [
        (spec, label, seed, config["strategies"][label],
         spec.get("budget_per_dim", config["budget_per_dim"]), str(out), tensorboard)
        for spec, label, seed, name in job_list(config) if (name, label, seed) not in done_keys
    ]  # fmt: skip
    started = time.perf_counter()
    records = list(done)
    bar = progress_bar(len(tasks), progress, "run")
    try:
        for task, outcome in make_pool(backend, jobs, _pool_job).run(tasks, timeout=None):
            if isinstance(outcome, JobFailure):  # recorded nowhere else: say it, the others go on
                print(f"bench: {task[1]} seed {task[2]} on {problem_name(task[0])} failed: {outcome.error}")
            else:
                record, rows = outcome
                append_record(store, out / "curves.csv", record, rows)
                records.append(record)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - started
    write_outputs(records, out, config, elapsed, jobs)
    return records
