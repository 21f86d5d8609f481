"""The statistics of fixed-target benchmarking (COCO's): ERT, runtime quantiles, runtime ECDFs.

Pure functions of the runs' hits (the rollouts spent when a target was first reached, None if never)
and budgets spent. **ERT** (expected running time): rollouts spent by all runs, successful ones counted
up to their hit and the others in full (a run that stopped early is charged what it spent), divided by
the number of successes; ∞ without success. **Runtime ECDF**: the fraction of (problem, target, seed)
triples reached within x rollouts per dimension.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from trainers.experiments.bench.records import RunRecord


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


def pooled(runs: Sequence[RunRecord], label: str) -> tuple[list[float | None], list[float]]:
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


def best_ert(runs: Sequence[RunRecord], strategies: str | Sequence[str], label: str) -> tuple[float, int]:
    """The lowest pooled ERT / D (and its successes) among ``strategies`` on these runs."""
    chosen = [strategies] if isinstance(strategies, str) else list(strategies)
    best = (math.inf, 0)
    for name in chosen:
        hits, spent = pooled([r for r in runs if r.strategy == name], label)
        if hits:
            value = (ert(hits, spent), sum(h is not None for h in hits))
            best = min(best, value, key=lambda v: (v[0], -v[1]))
    return best
