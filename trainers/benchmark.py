"""The fixed-target harness (DESIGN §9): runtimes to reward targets, ERT, runtime ECDFs.

Each job runs one strategy's ask/tell loop directly on a batched reward function (no trainer, no env
wrappers) for one seed, until the rollout budget is spent, the strategy stops itself (pycma's
``stopped``) or its distribution collapses. After every update it records

- the reward of the policy **mean** (what the method returns; what methods are ranked on), and
- the best sample so far (what random search returns).

**Which evaluations are charged.** Only the rollouts a strategy asks for. The mean's evaluation after each
update is free, for every strategy alike: it is a measurement, not part of the search, and charging it
would add one rollout per update, i.e. penalise small populations (pycma's default 6 in 2-D: +17 %) and
the REPS family's N = 10 against large N. COCO, which charges every evaluation, sees only the asked
samples (see :mod:`trainers.bbob`), so its data are the best-sample-so-far ones.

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

import csv
import json
import math
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from trainers.base_strategy import largest_std

#: Default precision targets: fractions of the range between the initial mean's reward and the optimum.
PRECISIONS = (0.05, 0.01, 0.001, 0.0001)
#: A run has collapsed when its largest std is below this fraction of the initial largest std.
COLLAPSE_RATIO = 1e-8
RESULT_COLUMNS = (
    "problem", "group", "dim", "strategy", "seed", "target", "level",
    "rollouts_mean", "rollouts_best", "spent", "stop", "collapsed",
)  # fmt: skip
CURVE_COLUMNS = ("problem", "strategy", "seed", "update", "rollouts", "mean_reward", "best_reward", "max_std")


# ---------------------------------------------------------------------------------------------- problems
@dataclass(frozen=True)
class Target:
    """A reward level to reach (≥), with its label in tables (``"1%"``, ``"1e-08"``, ``"success"``)."""

    label: str
    level: float


@dataclass
class Problem:
    """A batched reward function with an initial distribution and its targets.

    ``mean_reward`` evaluates the policy mean without charging it (BBOB: an unobserved twin of the
    observed COCO problem); by default it is ``reward``. ``close`` releases resources (COCO's observer).
    """

    name: str
    dim: int
    reward: Callable[[np.ndarray], np.ndarray]
    init_mean: np.ndarray
    init_std: float
    targets: tuple[Target, ...]
    group: str = ""
    mean_reward: Callable[[np.ndarray], np.ndarray] | None = None
    close: Callable[[], None] | None = None

    def evaluate_mean(self, mean: np.ndarray) -> float:
        return float((self.mean_reward or self.reward)(mean[None])[0])


def precision_targets(
    initial: float, optimum: float, precisions: Sequence[float] = PRECISIONS
) -> tuple[Target, ...]:
    """Levels ``f* − p (f* − f0)`` for each precision p (labels like ``"1%"``, ``"0.01%"``)."""
    if not (math.isfinite(initial) and math.isfinite(optimum)) or optimum <= initial:
        raise ValueError(f"the optimum {optimum} must be finite and above the initial reward {initial}")
    for p in precisions:
        if not 0.0 < float(p) < 1.0:
            raise ValueError(f"precisions must be in (0, 1), got {p!r}")
    return tuple(Target(f"{100 * p:g}%", optimum - p * (optimum - initial)) for p in precisions)


def _multimodal_problem(spec: Mapping[str, Any]) -> Problem:
    from envs.multimodal import default_optima, multimodal_reward

    dim, n_optima = int(spec.get("dim", 2)), int(spec.get("n_optima", 3))
    optima = default_optima(dim, n_optima=n_optima)

    def reward(thetas: np.ndarray) -> np.ndarray:
        return multimodal_reward(thetas, optima)

    return _with_precisions(f"multimodal_d{dim}_k{n_optima}", dim, reward, ray_maximum(reward, optima), spec)


def ray_maximum(reward: Callable[[np.ndarray], np.ndarray], optima: np.ndarray) -> float:
    """The maximum of eq. (12) for a symmetric set of optima (any ψ_i maps onto any other).

    With K ≥ 5 the maxima move inward from the ψ_i. The symmetries that fix ψ_0 fix its (unique nearby)
    maximum too, so it lies on the ray from the optima's mean ψ̄ through ψ_0: a 1-D search.
    """
    from scipy.optimize import minimize_scalar

    centre, direction = optima.mean(axis=0), optima[0] - optima.mean(axis=0)

    def along(t: float) -> float:
        return -float(reward((centre + t * direction)[None])[0])

    result = minimize_scalar(along, bounds=(0.0, 1.5), method="bounded", options={"xatol": 1e-12})
    return max(-float(result.fun), -along(1.0))


def _function_problem(spec: Mapping[str, Any]) -> Problem:
    from envs.functions import make_function

    dim = int(spec.get("dim", 2))
    kwargs = dict(spec.get("kwargs", {}))
    function = make_function(str(spec["function"]), dim, **kwargs)
    return _with_precisions(f"{function.name}_d{dim}", dim, function, function.optimum_reward, spec)


def _with_precisions(
    name: str, dim: int, reward: Callable[[np.ndarray], np.ndarray], optimum: float, spec: Mapping[str, Any]
) -> Problem:
    mean = np.broadcast_to(np.asarray(spec.get("init_mean", 0.0), dtype=np.float64), (dim,)).copy()
    initial = float(reward(mean[None])[0])
    targets = precision_targets(initial, optimum, spec.get("precisions", PRECISIONS))
    return Problem(
        str(spec.get("name", name)), dim, reward, mean, float(spec.get("init_std", 1.0)), targets,
        str(spec.get("group", "")),
    )  # fmt: skip


def _env_problem(spec: Mapping[str, Any]) -> Problem:
    """Bottles (kinematic backend) or circle through the env's ``evaluate_batch``."""
    kind = spec["kind"]
    if kind == "bottles":
        from envs.wam.bottles import WamBottlesEnv

        kwargs = {
            "backend": "kinematic",
            "layout": {"bottle_fractions": [0.42, 0.58]},
            **spec.get("kwargs", {}),
        }
        env: Any = WamBottlesEnv(**kwargs)
    else:
        from envs.wam.circle import WamCircleEnv

        env = WamCircleEnv(**spec.get("kwargs", {}))
    dim = int(env.action_space.shape[0])

    def reward(thetas: np.ndarray) -> np.ndarray:
        return np.asarray(env.evaluate_batch(thetas)[0], dtype=np.float64)

    mean = np.zeros(dim)
    initial = float(reward(mean[None])[0])
    targets = _bottle_targets(initial) if kind == "bottles" else _circle_targets(initial, spec)
    return Problem(
        kind, dim, reward, mean, float(spec.get("init_std", 1.0)), targets, str(spec.get("group", ""))
    )


#: The bottle task's reward cannot exceed −0.15 × 0.7 m (the straight line's length, which knocks both
#: bottles), so precisions are measured against that bound; "success" is eq. (14)'s R > −1.
BOTTLES_BOUND = -0.105
#: Circle cost targets: fractions of the demonstration's cost (θ = 0). 30 REPS updates of 50 reach ≈ 0.47.
CIRCLE_FRACTIONS = (0.75, 0.6, 0.5, 0.48)


def _bottle_targets(initial: float) -> tuple[Target, ...]:
    success = Target("success", float(np.nextafter(-1.0, 0.0)))
    return (success, *precision_targets(initial, BOTTLES_BOUND, PRECISIONS[:3]))


def _circle_targets(initial: float, spec: Mapping[str, Any]) -> tuple[Target, ...]:
    fractions = spec.get("cost_fractions", CIRCLE_FRACTIONS)
    return tuple(Target(f"cost {f:g}×demo", initial * float(f)) for f in fractions)


PROBLEM_KINDS: dict[str, Callable[[Mapping[str, Any]], Problem]] = {
    "multimodal": _multimodal_problem,
    "function": _function_problem,
    "bottles": _env_problem,
    "circle": _env_problem,
}


def build_problem(
    spec: Mapping[str, Any], seed: int = 0, workdir: str | None = None, algorithm: str = "solver"
) -> Problem:
    """The problem of a spec (``{"kind": "multimodal", "dim": 5, "n_optima": 3}``, ``{"kind": "bbob",
    "function": 3, "dim": 5}``, ...). ``seed``, ``workdir`` and ``algorithm`` matter only for BBOB: the
    instance, where COCO's ``exdata/`` goes, and the name of its data folder."""
    kind = spec.get("kind")
    if kind == "bbob":
        from trainers.bbob import bbob_problem

        return bbob_problem(spec, seed, workdir, algorithm)
    if kind not in PROBLEM_KINDS:
        raise ValueError(f"problem kind must be one of {[*PROBLEM_KINDS, 'bbob']}, got {kind!r}")
    return _cached_problem(json.dumps(dict(spec), sort_keys=True))


@lru_cache(maxsize=64)
def _cached_problem(key: str) -> Problem:
    spec = json.loads(key)
    return PROBLEM_KINDS[spec["kind"]](spec)


# ---------------------------------------------------------------------------------------------- strategies
def default_popsize(dim: int) -> int:
    """pycma's default population 4 + ⌊3 ln D⌋."""
    return 4 + math.floor(3.0 * math.log(dim))


def _cmaes_supports_restarts() -> bool:
    from trainers.cmaes import CMAES

    return "restarts" in CMAES.defaults


def standard_strategies(
    ns: Sequence[int] = (10, 20, 50, 100),
    reuse: int = 4,
    families: Sequence[str] = ("reps", "ndreps", "dreps"),
) -> dict[str, dict[str, Any]]:
    """The issue's line-up: the REPS family at each N (reuse ``reuse``·N), pycma with its default
    population and with population N, pycma-IPOP (when ``cmaes`` supports restarts) and random search."""
    specs: dict[str, dict[str, Any]] = {}
    for family in families:
        for n in ns:
            specs[f"{family}-N{n}"] = {"strategy": family, "n": n, "params": {"n_reuse": reuse * n}}
    if "dreps" in families:  # the paper's DREPS beside the improved default (issue 12's ablation)
        for n in ns:
            params = {"n_reuse": reuse * n, "variant": "paper"}
            specs[f"dreps-paper-N{n}"] = {"strategy": "dreps", "n": n, "params": params}
    specs["cmaes-default"] = {"strategy": "cmaes", "n": "default", "params": {}}
    for n in ns:
        specs[f"cmaes-N{n}"] = {"strategy": "cmaes", "n": n, "params": {}}
    if _cmaes_supports_restarts():
        specs["cmaes-ipop"] = {
            "strategy": "cmaes",
            "n": "default",
            "params": {"restarts": 9, "incpopsize": 2},
        }
    specs["random"] = {"strategy": "random", "n": 10, "params": {}}
    return specs


def _batch_size(spec: Mapping[str, Any], dim: int) -> int:
    n = spec.get("n", 20)
    return default_popsize(dim) if n == "default" else int(n)


def _make(spec: Mapping[str, Any], problem: Problem, seed: int, n: int) -> Any:
    from trainers.strategies import make_strategy

    params = dict(spec.get("params", {}))
    if spec["strategy"] == "cmaes" and params.get("restarts") is None:
        params.setdefault("popsize", n)  # today's cmaes takes its population from the first ask
    cov = problem.init_std**2 * np.eye(problem.dim)
    return make_strategy(spec["strategy"], problem.init_mean, cov, seed=seed, **params)


# ---------------------------------------------------------------------------------------------- one run
@dataclass
class RunRecord:
    """Everything the tables need from one (problem, strategy, seed) run (a line of ``runs.jsonl``)."""

    problem: str
    group: str
    dim: int
    strategy: str
    seed: int
    budget: int
    spent: int = 0
    updates: int = 0
    stop: str = "budget"
    targets: list[tuple[str, float]] = field(default_factory=list)
    hits_mean: list[int | None] = field(default_factory=list)
    hits_best: list[int | None] = field(default_factory=list)
    initial_reward: float = math.nan
    final_mean_reward: float = math.nan
    best_reward: float = -math.inf
    collapsed: bool = False
    guards: dict[str, int] = field(default_factory=dict)
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.problem, self.strategy, self.seed)


@dataclass
class _Curve:
    rows: list[tuple[int, int, float, float, float]] = field(default_factory=list)

    def add(self, update: int, spent: int, mean: float, best: float, std: float) -> None:
        self.rows.append((update, spent, mean, best, std))


def run_one(
    problem: Problem, spec: Mapping[str, Any], label: str, seed: int, budget: int
) -> tuple[RunRecord, _Curve]:
    """One seeded run of strategy ``spec`` on ``problem`` until the budget, its stop or collapse."""
    started, cpu_started = time.perf_counter(), time.process_time()
    n = _batch_size(spec, problem.dim)
    strategy = _make(spec, problem, seed, n)
    levels = np.array([t.level for t in problem.targets])
    record = RunRecord(problem.name, problem.group, problem.dim, label, seed, budget)
    record.targets = [(t.label, t.level) for t in problem.targets]
    record.hits_mean, record.hits_best = [None] * len(levels), [None] * len(levels)
    curve = _Curve()
    record.initial_reward = mean_reward = problem.evaluate_mean(strategy.mean)
    initial_std = largest_std(strategy.cov)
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
        std = largest_std(strategy.cov)
        curve.add(record.updates, record.spent, mean_reward, record.best_reward, std)
        if not math.isfinite(std):
            record.stop = "diverged"
            break
        if all(h is not None for h in record.hits_mean + record.hits_best):
            record.stop = "solved"
            break
        if std < COLLAPSE_RATIO * initial_std and not _can_restart(strategy):
            record.stop = "collapsed"
            record.collapsed = record.hits_mean[-1] is None
            break
    record.final_mean_reward = mean_reward
    record.wall_seconds = time.perf_counter() - started
    record.cpu_seconds = time.process_time() - cpu_started
    return record, curve


def _mark_hits(hits: list[int | None], levels: np.ndarray, reward: float, spent: int) -> None:
    for i, level in enumerate(levels):
        if hits[i] is None and reward >= level:
            hits[i] = spent


def _can_restart(strategy: Any) -> bool:
    """True while an IPOP strategy has restarts left: its own stop test, not the collapse rule, ends
    its runs (pycma's ``tolx`` fires far below ``COLLAPSE_RATIO``; ending the run there would deny
    pycma-IPOP the restarts it is configured with)."""
    restarts = int(getattr(strategy, "params", {}).get("restarts") or 0)
    return getattr(strategy, "restarts_done", restarts) < restarts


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


def _write_tensorboard(log_dir: Path, curve: _Curve) -> None:
    """One scalar per update against rollouts: ``bench/mean_reward``, ``bench/best_reward``, ``max_std``."""
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(log_dir))
    for _, spent, mean, best, std in curve.rows:
        writer.add_scalar("bench/mean_reward", mean, spent)
        if math.isfinite(best):
            writer.add_scalar("bench/best_reward", best, spent)
        writer.add_scalar("bench/max_std", std, spent)
    writer.close()


# ---------------------------------------------------------------------------------------------- statistics
def ert(hits: Sequence[float | None], spent: Sequence[float]) -> float:
    """COCO's expected running time: (Σ over runs of hit-or-spent) / successes (∞ without success)."""
    successes = sum(h is not None for h in hits)
    if successes == 0:
        return math.inf
    total = sum(float(h) if h is not None else float(s) for h, s in zip(hits, spent, strict=True))
    return total / successes


def runtime_quantiles(hits: Sequence[float | None]) -> tuple[float, float, float]:
    """25 %, 50 %, 75 % of the runtimes, unsuccessful runs counting as ∞ (so a median needs half)."""
    values = np.sort([math.inf if h is None else float(h) for h in hits])
    if len(values) == 0:
        return (math.nan, math.nan, math.nan)
    return tuple(float(np.quantile(values, q, method="inverted_cdf")) for q in (0.25, 0.5, 0.75))  # type: ignore[return-value]


def ecdf(runtimes_per_dim: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Steps of the runtime ECDF: sorted finite runtimes x and the fraction of *all* triples ≤ x."""
    values = np.asarray(runtimes_per_dim, dtype=np.float64)
    finite = np.sort(values[np.isfinite(values)])
    return finite, np.arange(1, len(finite) + 1) / max(len(values), 1)


def triples(
    records: Iterable[RunRecord], which: str = "mean", labels: Sequence[str] | None = None
) -> dict[str, list[float]]:
    """Per strategy, the runtime / D of every (problem, target, seed) triple (∞ if not reached);
    ``labels`` restricts the targets (default: all of each problem)."""
    out: dict[str, list[float]] = {}
    for record in records:
        hits = record.hits_mean if which == "mean" else record.hits_best
        chosen = [
            h for (label, _), h in zip(record.targets, hits, strict=True) if labels is None or label in labels
        ]
        out.setdefault(record.strategy, []).extend(math.inf if h is None else h / record.dim for h in chosen)
    return out


# ---------------------------------------------------------------------------------------------- runner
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
    from trainers.compare import _progress_bar
    from trainers.pools import JobFailure, make_pool

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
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
        for spec, label, seed, name in _tasks(config) if (name, label, seed) not in done_keys
    ]  # fmt: skip
    started = time.perf_counter()
    records = list(done)
    bar = _progress_bar(len(tasks), progress)
    try:
        for task, outcome in make_pool(backend, jobs, _pool_job).run(tasks, timeout=None):
            if isinstance(outcome, JobFailure):  # recorded nowhere else: say it, the others go on
                print(f"bench: {task[1]} seed {task[2]} on {problem_name(task[0])} failed: {outcome.error}")
            else:
                record, rows = outcome
                _append(store, out / "curves.csv", record, rows)
                records.append(record)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - started
    write_outputs(records, out, config, elapsed, jobs)
    return records


def normalise_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Check a benchmark config and fill its defaults (``strategies: standard`` is expanded)."""
    cfg = dict(config)
    if cfg.get("bbob"):
        from trainers.bbob import suite_problems

        suite = dict(cfg["bbob"])
        instances = [int(i) for i in suite.pop("instances", range(1, 6))]
        extra = [{**spec, "seeds": instances} for spec in suite_problems(**suite)]
        cfg["problems"] = [*cfg.get("problems", []), *extra]
    if not cfg.get("problems"):
        raise ValueError("config needs a non-empty 'problems' list")
    strategies = cfg.get("strategies", "standard")
    cfg["strategies"] = standard_strategies() if strategies == "standard" else dict(strategies)
    for label, spec in cfg["strategies"].items():
        if not isinstance(spec, Mapping) or "strategy" not in spec:
            raise ValueError(f"strategy {label!r} needs a mapping with a 'strategy' name")
    _check_ratios(cfg.get("ratios", []), cfg["strategies"])
    seeds = cfg.get("seeds", 20)
    cfg["seeds"] = list(range(int(seeds))) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not cfg["seeds"]:
        raise ValueError("seeds must not be empty")
    budget = float(cfg.get("budget_per_dim", 1000))
    if not (math.isfinite(budget) and budget > 0):
        raise ValueError(f"budget_per_dim must be positive and finite, got {budget!r}")
    cfg["budget_per_dim"] = budget
    cfg.setdefault("name", "bench")
    return cfg


def _check_ratios(ratios: Any, strategies: Mapping[str, Any]) -> None:
    """Each ratio entry needs a ``strategy`` and a ``reference``, naming strategies of the config."""
    if not isinstance(ratios, list):
        raise ValueError(f"ratios must be a list of {{strategy, reference}} mappings, got {ratios!r}")
    for entry in ratios:
        if not isinstance(entry, Mapping) or not {"strategy", "reference"} <= set(entry):
            raise ValueError(f"each ratio needs 'strategy' and 'reference', got {entry!r}")
        for key in ("strategy", "reference"):
            names = [entry[key]] if isinstance(entry[key], str) else list(entry[key])
            unknown = [n for n in names if n not in strategies]
            if not names or unknown:
                raise ValueError(f"ratio {key} names unknown strategies {unknown or names!r}")


def _tasks(config: Mapping[str, Any]) -> list[tuple[dict[str, Any], str, int, str]]:
    """(problem spec, strategy label, seed, problem name) for every job; names come from the specs."""
    tasks = []
    for spec in config["problems"]:
        seeds = spec.get("seeds", config["seeds"])
        for label in spec.get("strategies", config["strategies"]):
            tasks.extend((dict(spec), label, int(seed), problem_name(spec)) for seed in seeds)
    return tasks


def problem_name(spec: Mapping[str, Any]) -> str:
    """The name a spec's problem will carry (without building it)."""
    if "name" in spec:
        return str(spec["name"])
    kind, dim = spec.get("kind"), spec.get("dim", 2)
    if kind == "multimodal":
        return f"multimodal_d{dim}_k{spec.get('n_optima', 3)}"
    if kind == "function":
        name = spec["function"]
        if name == "mixture":
            name = f"mixture{int(spec.get('kwargs', {}).get('n_local', 4)) + 1}"
        return f"{name}_d{dim}"
    if kind == "bbob":
        return f"bbob_f{int(spec['function']):02d}_d{int(dim):02d}"
    return str(kind)


def _append(store: Path, curves: Path, record: RunRecord, rows: Sequence[tuple]) -> None:
    with store.open("a", encoding="utf-8") as handle:
        handle.write(json.dumps(asdict(record)) + "\n")
    with curves.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        for update, spent, mean, best, std in rows:
            writer.writerow([record.problem, record.strategy, record.seed, update, spent,
                             f"{mean:.10g}", f"{best:.10g}", f"{std:.6g}"])  # fmt: skip


def load_records(path: Path) -> list[RunRecord]:
    """The runs stored in ``runs.jsonl`` (a torn last line from an interrupted run is dropped)."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            data = json.loads(line)
        except json.JSONDecodeError:
            continue
        data["targets"] = [tuple(t) for t in data["targets"]]
        records.append(RunRecord(**data))
    return records


# ---------------------------------------------------------------------------------------------- outputs
def _sorted(records: Iterable[RunRecord]) -> list[RunRecord]:
    return sorted(records, key=lambda r: (r.group, r.dim, r.problem, r.strategy, r.seed))


def write_outputs(
    records: Sequence[RunRecord], out: Path, config: Mapping[str, Any], elapsed: float, jobs: int
) -> None:
    """results.csv, ert.md and the ECDF figures from the finished runs (order-independent)."""
    records = _sorted(records)
    write_results_csv(records, out / "results.csv")
    order = list(config["strategies"])
    groups = _groups(records, config)
    (out / "ert.md").write_text(ert_markdown(records, config, groups, order, elapsed, jobs), encoding="utf-8")
    headline = config.get("headline_targets", ("1%", "0.1%"))
    chosen = config.get("headline_groups")  # the README's columns; default every group and problem
    shown = {name: groups[name] for name in chosen if name in groups} if chosen else groups
    text = headline_markdown(records, shown, order, headline, problems=not chosen)
    (out / "headline.md").write_text(text, encoding="utf-8")
    if config.get("ratios"):
        text = ratio_markdown(records, groups, config["ratios"], headline)
        (out / "ratios.md").write_text(text, encoding="utf-8")
    labels = config.get("ecdf_targets")
    plot_ecdf(records, out / "ecdf.png", f"{config['name']}: all problems", order, labels)
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        plot_ecdf(chosen, out / f"ecdf_{_slug(name)}.png", f"{config['name']}: {name}", order, labels)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_").lower()


def _groups(records: Sequence[RunRecord], config: Mapping[str, Any]) -> dict[str, set[str]]:
    """Configured groups, else the problems' own group labels (BBOB: function group and D), plus the
    ``merged_groups`` (name → list of those groups) of the config."""
    groups: dict[str, set[str]] = {}
    if config.get("groups"):
        groups = {name: set(members) for name, members in config["groups"].items()}
    else:
        for record in records:
            if record.group:
                groups.setdefault(record.group, set()).add(record.problem)
    for name, parts in config.get("merged_groups", {}).items():  # unions, e.g. one BBOB group over D
        groups[name] = set().union(*(groups.get(part, set()) for part in parts))
    return groups


def write_results_csv(records: Sequence[RunRecord], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(RESULT_COLUMNS)
        for r in records:
            for (label, level), hit_mean, hit_best in zip(r.targets, r.hits_mean, r.hits_best, strict=True):
                writer.writerow([
                    r.problem, r.group, r.dim, r.strategy, r.seed, label, f"{level:.10g}",
                    "" if hit_mean is None else hit_mean, "" if hit_best is None else hit_best,
                    r.spent, r.stop, int(r.collapsed),
                ])  # fmt: skip


def _fmt(value: float) -> str:
    if math.isinf(value):
        return "∞"
    return f"{value:.3g}" if value < 1e4 else f"{value:.2e}"


def _by(records: Iterable[RunRecord], *keys: str) -> dict[tuple, list[RunRecord]]:
    out: dict[tuple, list[RunRecord]] = {}
    for r in records:
        out.setdefault(tuple(getattr(r, k) for k in keys), []).append(r)
    return out


def ert_markdown(
    records: Sequence[RunRecord],
    config: Mapping[str, Any],
    groups: Mapping[str, set[str]],
    order: Sequence[str],
    elapsed: float,
    jobs: int,
) -> str:
    """Per problem: ERT (successes/runs) and median [IQR] per target; per group: pooled ERT / D; then
    premature-collapse rates and KL-guard rung shares per strategy."""
    cpu = sum(r.cpu_seconds for r in records)
    seeds = _seed_text(sorted({r.seed for r in records}))
    lines = [
        f"# {config['name']}: fixed-target results",
        "",
        f"Budget {config['budget_per_dim']:g} rollouts × D per run; seeds {seeds}; "
        "runtime = rollouts charged until the reward of the policy **mean** first reaches the target "
        "(the mean's own evaluation is not charged). ERT = rollouts of all runs (successes up to the hit) "
        "/ successes. Cells: ERT (successes/runs).",
        f"Wall time of this invocation {elapsed:.1f} s with {jobs} jobs; CPU time of all runs {cpu:.1f} s.",
        "",
    ]
    shown = config.get("table_targets")
    for (problem,), runs in _by(records, "problem").items():
        lines += _problem_table(problem, runs, order, shown)
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        if chosen:
            lines += _group_table(name, chosen, order, shown)
    lines += _collapse_table(records, order)
    return "\n".join(lines) + "\n"


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if not seeds:
        return "none"
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]} ({len(seeds)})"
    return ", ".join(map(str, seeds))


def _ordered(keys: Iterable[str], order: Sequence[str]) -> list[str]:
    rank = {k: i for i, k in enumerate(order)}
    return sorted(set(keys), key=lambda k: (rank.get(k, len(rank)), k))


def _shown(labels: Sequence[str], shown: Sequence[str] | None) -> list[tuple[int, str]]:
    return [(i, label) for i, label in enumerate(labels) if shown is None or label in shown]


def _problem_table(
    problem: str, runs: Sequence[RunRecord], order: Sequence[str], shown: Sequence[str] | None
) -> list[str]:
    columns = _shown([label for label, _ in runs[0].targets], shown)
    labels = [label for _, label in columns]
    header = (
        "| strategy | "
        + " | ".join(f"{t} ERT" for t in labels)
        + " | "
        + " | ".join(f"{t} median [IQR]" for t in labels)
        + " |"
    )
    lines = [f"## {problem} (D = {runs[0].dim})", "", header, "|---" * (1 + 2 * len(labels)) + "|"]
    per_strategy = _by(runs, "strategy")
    for name in _ordered((s for (s,) in per_strategy), order):
        chosen = per_strategy[(name,)]
        spent = [r.spent for r in chosen]
        erts, quants = [], []
        for i, _ in columns:
            hits = [r.hits_mean[i] for r in chosen]
            successes = sum(h is not None for h in hits)
            erts.append(f"{_fmt(ert(hits, spent))} ({successes}/{len(chosen)})")
            q1, q2, q3 = runtime_quantiles(hits)
            quants.append(f"{_fmt(q2)} [{_fmt(q1)}–{_fmt(q3)}]")
        lines.append(f"| {name} | " + " | ".join(erts) + " | " + " | ".join(quants) + " |")
    return [*lines, ""]


def _group_table(
    name: str, runs: Sequence[RunRecord], order: Sequence[str], shown: Sequence[str] | None
) -> list[str]:
    """Pooled over the group's problems: ERT/D = Σ (hit or spent)/D over runs / successes, per target."""
    labels = [label for label, _ in runs[0].targets]
    if any([label for label, _ in r.targets] != labels for r in runs):
        labels = sorted({label for r in runs for label, _ in r.targets})
    labels = [label for _, label in _shown(labels, shown)]
    lines = [
        f"## group {name}: pooled ERT / D ({len({r.problem for r in runs})} problems)",
        "",
        "| strategy | " + " | ".join(labels) + " |",
        "|---" * (1 + len(labels)) + "|",
    ]
    per_strategy = _by(runs, "strategy")
    for strategy in _ordered((s for (s,) in per_strategy), order):
        cells = []
        for label in labels:
            hits, spent = _pooled(per_strategy[(strategy,)], label)
            cells.append(f"{_fmt(ert(hits, spent))} ({sum(h is not None for h in hits)}/{len(hits)})")
        lines.append(f"| {strategy} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _pooled(runs: Sequence[RunRecord], label: str) -> tuple[list[float | None], list[float]]:
    hits: list[float | None] = []
    spent: list[float] = []
    for r in runs:
        index = [t for t, _ in r.targets].index(label) if label in [t for t, _ in r.targets] else None
        if index is None:
            continue
        hit = r.hits_mean[index]
        hits.append(None if hit is None else hit / r.dim)
        spent.append(r.spent / r.dim)
    return hits, spent


def headline_markdown(
    records: Sequence[RunRecord],
    groups: Mapping[str, set[str]],
    order: Sequence[str],
    labels: Sequence[str],
    problems: bool = True,
) -> str:
    """The README's view: per target, one row per strategy and a column per group (pooled ERT / D) and,
    with ``problems``, per problem (ERT in rollouts); cells ERT (successes/runs), – where a column has
    no such target."""
    columns: list[tuple[str, list[RunRecord], bool]] = []
    for name, members in groups.items():
        chosen = [r for r in records if r.problem in members]
        if chosen:
            columns.append((f"{name} (ERT/D)", chosen, True))
    if problems:
        columns += [(problem, runs, False) for (problem,), runs in _by(records, "problem").items()]
    lines: list[str] = []
    for label in labels:
        lines += [f"### target {label}", "", "| strategy | " + " | ".join(c[0] for c in columns) + " |"]
        lines.append("|---" * (1 + len(columns)) + "|")
        for strategy in _ordered({r.strategy for r in records}, order):
            cells = [_headline_cell([r for r in runs if r.strategy == strategy], label, per_dim)
                     for _, runs, per_dim in columns]  # fmt: skip
            lines.append(f"| {strategy} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _headline_cell(runs: Sequence[RunRecord], label: str, per_dim: bool) -> str:
    hits, spent = _pooled(runs, label)
    if not hits:
        return "–"
    if not per_dim:  # one problem: rollouts, not per dimension
        hits = [None if h is None else h * runs[0].dim for h in hits]
        spent = [s * runs[0].dim for s in spent]
    return f"{_fmt(ert(hits, spent))} ({sum(h is not None for h in hits)}/{len(hits)})"


def ratio_markdown(
    records: Sequence[RunRecord],
    groups: Mapping[str, set[str]],
    ratios: Sequence[Mapping[str, Any]],
    labels: Sequence[str],
) -> str:
    """ERT ratios of strategies against references measured in the same run, per group and target.

    Each entry of ``ratios`` names ``strategy`` and ``reference`` (a label or a list of labels: the
    best, i.e. lowest, pooled ERT / D among them is taken, so "REPS' best N" or "pycma's best setting"
    is one entry) and an optional ``name``. A cell is ``ERT ratio (successes : reference successes)``;
    a ratio below 1 means the strategy is faster. ∞ when only the reference succeeds, 0 when only the
    strategy does, – when neither does.
    """
    lines = ["# ERT ratios (pooled ERT / D of the group; best of each list)", ""]
    names = [str(r.get("name", f"{_names(r['strategy'])} / {_names(r['reference'])}")) for r in ratios]
    group_runs = [(name, [r for r in records if r.problem in members]) for name, members in groups.items()]
    for label in labels:
        lines += [f"## target {label}", "", "| group | " + " | ".join(names) + " |"]
        lines.append("|---" * (1 + len(names)) + "|")
        for group, runs in group_runs:
            if not any(label in [t for t, _ in r.targets] for r in runs):
                continue
            cells = [_ratio_cell(runs, ratio, label) for ratio in ratios]
            lines.append(f"| {group} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _names(value: str | Sequence[str]) -> str:
    return value if isinstance(value, str) else " | ".join(value)


def _best_ert(runs: Sequence[RunRecord], strategies: str | Sequence[str], label: str) -> tuple[float, int]:
    """The lowest pooled ERT / D (and its successes) among ``strategies`` on these runs."""
    chosen = [strategies] if isinstance(strategies, str) else list(strategies)
    best = (math.inf, 0)
    for name in chosen:
        hits, spent = _pooled([r for r in runs if r.strategy == name], label)
        if hits:
            value = (ert(hits, spent), sum(h is not None for h in hits))
            best = min(best, value, key=lambda v: (v[0], -v[1]))
    return best


def _ratio_cell(runs: Sequence[RunRecord], ratio: Mapping[str, Any], label: str) -> str:
    value, successes = _best_ert(runs, ratio["strategy"], label)
    reference, reference_successes = _best_ert(runs, ratio["reference"], label)
    counts = f"({successes} : {reference_successes})"
    if math.isinf(value) and math.isinf(reference):
        return f"– {counts}"
    if math.isinf(reference):
        return f"0 {counts}"
    return f"{'∞' if math.isinf(value) else f'{value / reference:.2f}'} {counts}"


def _collapse_table(records: Sequence[RunRecord], order: Sequence[str]) -> list[str]:
    per_strategy = _by(records, "strategy")
    rungs = sorted({g for r in records for g in r.guards})
    lines = [
        "## premature collapse and KL-guard rungs (all problems)",
        "",
        f"Collapsed = largest std < {COLLAPSE_RATIO:g} × initial before the mean reached the finest target. "
        "Rung shares are over all updates of all runs.",
        "",
        "| strategy | runs | collapsed | stopped by strategy | " + " | ".join(rungs) + " |",
        "|---" * (4 + len(rungs)) + "|",
    ]
    for name in _ordered((s for (s,) in per_strategy), order):
        runs = per_strategy[(name,)]
        total = sum(sum(r.guards.values()) for r in runs) or 1
        shares = [f"{100 * sum(r.guards.get(g, 0) for r in runs) / total:.1f} %" for g in rungs]
        collapsed = sum(r.collapsed for r in runs)
        stopped = sum(r.stop == "stopped" for r in runs)
        lines.append(
            f"| {name} | {len(runs)} | {collapsed} ({100 * collapsed / len(runs):.0f} %) | {stopped} | "
            + " | ".join(shares) + " |"
        )  # fmt: skip
    return [*lines, ""]


#: One colour map per strategy family; darker = larger N (in the order of the line-up).
FAMILY_COLOURS = {"reps": "Blues", "ndreps": "Greens", "dreps": "Reds", "cmaes": "Purples", "random": "Greys"}


def _family(name: str) -> str:
    """A label's family: its prefix before the first "-" or "+" (``dreps-N20``, ``dreps+rate`` → dreps)."""
    return re.split(r"[-+]", name, maxsplit=1)[0]


def _line_style(name: str, names: Sequence[str], plt: Any) -> tuple[Any, str]:
    """Colour by family, shade and line style by position in the family; pycma dashed. Families without
    a colour of their own (a config's custom labels) take distinct colours of ``tab10``."""
    family = _family(name)
    members = [n for n in names if _family(n) == family]
    index = members.index(name)
    if family not in FAMILY_COLOURS:
        others = list(dict.fromkeys(_family(n) for n in names if _family(n) not in FAMILY_COLOURS))
        return plt.get_cmap("tab10")(others.index(family) % 10), ("-", "--", "-.", ":")[index % 4]
    shade = 0.45 + 0.5 * index / max(len(members) - 1, 1)
    style = "--" if family == "cmaes" else ("-", "-.", ":")[index % 3] if len(members) > 4 else "-"
    return plt.get_cmap(FAMILY_COLOURS[family])(shade if family != "random" else 0.6), style


def plot_ecdf(
    records: Sequence[RunRecord],
    path: Path,
    title: str,
    order: Sequence[str],
    labels: Sequence[str] | None = None,
) -> None:
    """Runtime ECDF per strategy over (problem, target, seed) triples, against rollouts / D (log x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per_strategy = triples(records, labels=labels)
    figure, axis = plt.subplots(figsize=(8, 5))
    largest = max((r.budget / r.dim for r in records), default=10.0)
    names = _ordered(per_strategy, order)
    for name in names:
        x, y = ecdf(per_strategy[name])
        # runtime 0 (the initial mean already there) sits at the left edge of the log axis
        xs = np.concatenate([[0.5], np.maximum(x, 0.5), [largest]])
        ys = np.concatenate([[0.0], y, [y[-1] if len(y) else 0.0]])
        colour, style = _line_style(name, names, plt)
        axis.step(xs, ys, where="post", label=name, color=colour, linestyle=style)
    n_triples = len(next(iter(per_strategy.values()), []))
    axis.set(
        xscale="log", xlabel="rollouts / D", ylabel="fraction of (problem, target, seed) reached",
        ylim=(0, 1), title=f"{title} ({n_triples} triples per strategy)",
    )  # fmt: skip
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize="x-small", ncol=2, loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


# ---------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: Any) -> None:
    """Arguments of ``dreps-gym bench CONFIG``."""
    parser.add_argument("config", type=Path, help="benchmark YAML, e.g. configs/bench_paper.yaml")
    parser.add_argument("--out", type=Path, help="output folder (default: runs/bench/<config name>)")
    parser.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="parallel processes (default: 2; 1 runs in this process: on a busy machine export "
        "OPENBLAS_NUM_THREADS=1 first, a multi-threaded BLAS makes the tiny solves far slower)",
    )
    parser.add_argument("--backend", choices=("loky", "ray"), default="loky", help="loky (default) or ray")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default: the config's)")
    parser.add_argument("--resume", action="store_true", help="keep the runs in OUT/runs.jsonl, run the rest")
    parser.add_argument("--no-tensorboard", action="store_true", help="skip the per-run TensorBoard logs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def load_bench_config(path: Path) -> dict[str, Any]:
    import yaml

    if not Path(path).is_file():
        raise ValueError(f"config file not found: {path}")
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a benchmark config must be a mapping")
    return data


def run(args: Any) -> int:
    """``dreps-gym bench``: run the config and print ert.md."""
    config = load_bench_config(args.config)
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        config["seeds"] = args.seeds
    out = args.out or Path("runs") / "bench" / str(config.get("name", "bench"))
    run_benchmark(config, out, jobs=args.jobs, backend=args.backend, resume=args.resume,
                  progress=not args.quiet, tensorboard=not args.no_tensorboard)  # fmt: skip
    print((Path(out) / "ert.md").read_text(encoding="utf-8"))
    print(f"wrote {out}/results.csv, ert.md, ecdf*.png, curves.csv, runs.jsonl")
    return 0
