"""A benchmark config: its problems, its strategy line-up, seeds and budget, checked and completed."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trainers.experiments.bench.problems import problem_name


def default_popsize(dim: int) -> int:
    """pycma's default population 4 + ⌊3 ln D⌋."""
    return 4 + math.floor(3.0 * math.log(dim))


def _cmaes_supports_restarts() -> bool:
    from trainers.strategies.cmaes import CMAES

    return "restarts" in CMAES.defaults


def standard_strategies(
    ns: Sequence[int] = (10, 20, 50, 100),
    reuse: int = 4,
    families: Sequence[str] = ("reps", "ndreps", "dreps"),
) -> dict[str, dict[str, Any]]:
    """The standard line-up: the REPS family at each N (reuse ``reuse``·N), pycma with its default
    population and with population N, pycma-IPOP (when ``cmaes`` supports restarts), the ``cmaes``
    package's LRA-CMA-ES and sep-CMA-ES with their default population and with population N, and random
    search."""
    specs: dict[str, dict[str, Any]] = {}
    for family in families:
        for n in ns:
            specs[f"{family}-N{n}"] = {"strategy": family, "n": n, "params": {"n_reuse": reuse * n}}
    if "dreps" in families:  # the paper's DREPS beside the improved default (the ablation)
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
    for name in ("lra-cma", "sep-cma"):
        specs[f"{name}-default"] = {"strategy": name, "n": "default", "params": {}}
        for n in ns:
            specs[f"{name}-N{n}"] = {"strategy": name, "n": n, "params": {}}
    specs["random"] = {"strategy": "random", "n": 10, "params": {}}
    return specs


#: The keys of a benchmark config (``docs/benchmarks.md``); anything else is refused, naming the key.
BENCH_KEYS = (
    "name", "seeds", "budget_per_dim", "strategies", "problems", "bbob", "groups", "merged_groups",
    "ratios", "headline_targets", "headline_groups", "table_targets", "ecdf_targets",
)  # fmt: skip
STRATEGY_KEYS = ("strategy", "n", "params")


def is_bench_config(data: Mapping[str, Any]) -> bool:
    """A benchmark config has problems (or a bbob suite); a training config has an env."""
    return "env" not in data and ("problems" in data or "bbob" in data)


def _unknown_key(key: str, known: Sequence[str], where: str) -> ValueError:
    import difflib

    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f" (allowed: {', '.join(known)})"
    return ValueError(f"{where}{key}: unknown key{hint}")


def _check_strategy_specs(strategies: Mapping[str, Any]) -> None:
    """Each label maps to ``{strategy, n, params}`` naming a registered strategy and its parameters."""
    from trainers.arguments import check_strategy_params
    from trainers.strategies import STRATEGIES

    for label, spec in strategies.items():
        if not isinstance(spec, Mapping) or "strategy" not in spec:
            raise ValueError(f"strategies.{label}: needs a mapping with a 'strategy' name")
        for key in spec:
            if key not in STRATEGY_KEYS:
                raise _unknown_key(str(key), STRATEGY_KEYS, f"strategies.{label}.")
        name = str(spec["strategy"]).lower()
        if name not in STRATEGIES:
            raise ValueError(
                f"strategies.{label}.strategy: {spec['strategy']!r} is unknown ({sorted(STRATEGIES)})"
            )
        params = spec.get("params") or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"strategies.{label}.params: must be a mapping, got {params!r}")
        try:
            check_strategy_params(STRATEGIES[name], name, params)
        except ValueError as err:
            raise ValueError(f"strategies.{label}.params: {err}") from None


def _check_problem_kinds(problems: Sequence[Any]) -> None:
    from trainers.experiments.bench.problems import PROBLEM_KINDS

    kinds = [*PROBLEM_KINDS, "bbob"]
    for index, spec in enumerate(problems):
        if not isinstance(spec, Mapping) or spec.get("kind") not in kinds:
            kind = spec.get("kind") if isinstance(spec, Mapping) else spec
            raise ValueError(f"problems[{index}].kind: must be one of {kinds}, got {kind!r}")


def normalise_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Check a benchmark config and fill its defaults (``strategies: standard`` is expanded)."""
    for key in config:
        if key not in BENCH_KEYS:
            raise _unknown_key(str(key), BENCH_KEYS, "")
    cfg = dict(config)
    if cfg.get("bbob"):
        from trainers.experiments.bench.bbob import suite_problems

        suite = dict(cfg["bbob"])
        instances = [int(i) for i in suite.pop("instances", range(1, 6))]
        extra = [{**spec, "seeds": instances} for spec in suite_problems(**suite)]
        cfg["problems"] = [*cfg.get("problems", []), *extra]
    if not cfg.get("problems"):
        raise ValueError("config needs a non-empty 'problems' list")
    strategies = cfg.get("strategies", "standard")
    if strategies != "standard" and not isinstance(strategies, Mapping):
        raise ValueError(f"strategies: must be 'standard' or a mapping of labels, got {strategies!r}")
    cfg["strategies"] = standard_strategies() if strategies == "standard" else dict(strategies)
    _check_strategy_specs(cfg["strategies"])
    _check_problem_kinds(cfg["problems"])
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


#: ``bench --quick``: rollouts per dimension of every run (two updates at N = 20 in 2-D).
QUICK_BUDGET_PER_DIM = 20


def quick_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """A benchmark config cut to a smoke test (``bench --quick``, README's test): one seed, one problem
    per group, BBOB's first function of each group in its smallest D on instance 1, budgets of a few
    updates. Every strategy, report and figure still runs."""
    cfg = dict(config)
    cfg["seeds"] = 1
    if cfg.get("bbob"):
        from trainers.experiments.bench.bbob import function_group

        suite = dict(cfg["bbob"])
        functions = suite.get("functions", range(1, 25))
        firsts = {function_group(int(f)): int(f) for f in reversed(list(functions))}
        suite["functions"] = sorted(firsts.values())
        suite["dimensions"] = [min(int(d) for d in suite.get("dimensions", (2,)))]
        suite["instances"] = [1]
        cfg["bbob"] = suite
    kept: dict[str, dict[str, Any]] = {}
    for spec in cfg.get("problems", []):
        kept.setdefault(str(spec.get("group") or len(kept)), dict(spec))
    for spec in kept.values():
        spec.pop("seeds", None)
        spec["budget_per_dim"] = QUICK_BUDGET_PER_DIM
        if "budget" in spec:
            spec["budget"] = QUICK_BUDGET_PER_DIM * 2
    cfg["problems"] = list(kept.values())
    cfg["budget_per_dim"] = QUICK_BUDGET_PER_DIM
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


def job_list(config: Mapping[str, Any]) -> list[tuple[dict[str, Any], str, int, str]]:
    """(problem spec, strategy label, seed, problem name) for every job; names come from the specs."""
    tasks = []
    for spec in config["problems"]:
        seeds = spec.get("seeds", config["seeds"])
        for label in spec.get("strategies", config["strategies"]):
            tasks.extend((dict(spec), label, int(seed), problem_name(spec)) for seed in seeds)
    return tasks


def describe(config: Mapping[str, Any]) -> list[str]:
    """What ``validate`` prints of a normalised benchmark config: problems, strategies, seeds, runs."""
    problems = sorted({problem_name(spec) for spec in config["problems"]})
    return [
        f"  benchmark {config['name']}: {len(problems)} problems, {len(config['strategies'])} strategies, "
        f"{len(config['seeds'])} seeds, budget {config['budget_per_dim']:g} rollouts x D per run "
        f"(unless a problem sets its own), {len(job_list(config))} runs",
        f"  problems: {', '.join(problems[:12])}{' ...' if len(problems) > 12 else ''}",
        f"  strategies: {', '.join(config['strategies'])}",
    ]


def load_bench_config(path: Path) -> dict[str, Any]:
    from trainers.experiments.config import read_yaml

    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a benchmark config must be a mapping")
    return data
