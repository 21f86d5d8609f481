"""Cost of one DREPS ``tell`` whose batch holds one reward row at 1e150, against the usual ``tell``.

For each strategy, dimension D and batch size N and each seed: five ordinary updates on a shifted
|θ − 1|₁ reward, then the timed ones. The usual cost is the median of 20 further ordinary ``tell`` calls
(same strategy, D, N, seed, same state); the outlier cost is the median of 5 ``tell`` calls, each on a
copy of that state whose batch has one reward set to 1e150. The table gives, per (strategy, D, N), the
median usual cost, the worst outlier cost over the seeds, the worst ratio (outlier / usual, same seed)
and how many outlier updates stopped the dual solver (``info["message"]``, REPS' weights used).

    python benchmarks/bench_outlier_tell.py [--seeds 20]

Single-threaded BLAS; run with the machine otherwise idle (the shared lock).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import copy
import time
import warnings
from typing import Any

import numpy as np

from trainers.strategies import make_strategy

OUTLIER = 1e150
HEADER = "| strategy | D | N | usual tell (ms, median) | outlier tell (ms, worst) | worst ratio | stopped |"
CASES = [("dreps", 2, n) for n in (2, 3, 5, 10, 20)] + [("ndreps", 2, 5), ("dreps", 5, 10), ("dreps", 10, 20)]


def reward(thetas: np.ndarray) -> np.ndarray:
    return -np.abs(thetas - 1.0).sum(axis=1)


def _median_tell(strategy: Any, thetas: np.ndarray, rewards: np.ndarray, repeats: int) -> tuple[float, dict]:
    times, info = [], {}
    for _ in range(repeats):
        fresh = copy.deepcopy(strategy)
        start = time.perf_counter()
        info = fresh.tell(thetas, rewards)
        times.append(time.perf_counter() - start)
    return float(np.median(times)), info


def one_seed(name: str, dim: int, n: int, seed: int) -> tuple[float, float, bool]:
    """(usual seconds, outlier seconds, whether the outlier update stopped the dual solver)."""
    strategy = make_strategy(name, np.zeros(dim), np.eye(dim), seed=seed)
    for _ in range(5):
        thetas = strategy.ask(n)
        strategy.tell(thetas, reward(thetas))
    thetas = strategy.ask(n)
    rewards = reward(thetas)
    usual, _ = _median_tell(strategy, thetas, rewards, 20)
    spiked = rewards.copy()
    spiked[np.random.default_rng(seed).integers(n)] = OUTLIER
    outlier, info = _median_tell(strategy, thetas, spiked, 5)
    return usual, outlier, "dual solver stopped" in str(info.get("message", ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the 1e150 row overflows intermediate sums on purpose
    print(HEADER)
    print("|---|---|---|---|---|---|---|")
    worst = 0.0
    for name, dim, n in CASES:
        rows = [one_seed(name, dim, n, seed) for seed in range(args.seeds)]
        usual = np.array([r[0] for r in rows])
        outlier = np.array([r[1] for r in rows])
        ratio = float((outlier / usual).max())
        worst = max(worst, ratio)
        stopped = sum(r[2] for r in rows)
        print(
            f"| {name} | {dim} | {n} | {1e3 * np.median(usual):.2f} | {1e3 * outlier.max():.2f} "
            f"| {ratio:.1f} | {stopped}/{len(rows)} |"
        )
    print(f"\nworst ratio over all cases and seeds: {worst:.1f}")


if __name__ == "__main__":
    main()
