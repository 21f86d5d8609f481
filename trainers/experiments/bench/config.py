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


def normalise_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """Check a benchmark config and fill its defaults (``strategies: standard`` is expanded)."""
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


def job_list(config: Mapping[str, Any]) -> list[tuple[dict[str, Any], str, int, str]]:
    """(problem spec, strategy label, seed, problem name) for every job; names come from the specs."""
    tasks = []
    for spec in config["problems"]:
        seeds = spec.get("seeds", config["seeds"])
        for label in spec.get("strategies", config["strategies"]):
            tasks.extend((dict(spec), label, int(seed), problem_name(spec)) for seed in seeds)
    return tasks


def load_bench_config(path: Path) -> dict[str, Any]:
    from trainers.experiments.config import read_yaml

    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a benchmark config must be a mapping")
    return data
