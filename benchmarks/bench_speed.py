"""Speed of the core: one DREPS update (clustering + dual + WMLE + guard) and one REPS update for
N = 50, D = 20, and batched Multimodal2D evaluation. Targets: DREPS ≤ 2 ms, REPS ≤ 0.5 ms
(median over all calls on 10 independent batches), ≥ 10⁶ θ/s. The paper's clustering alone took 0.52 s
in MATLAB; its ratio to ours is printed.

    python benchmarks/bench_speed.py [--out docs/results/speed/core.md]
"""

from __future__ import annotations

import os

# Matrices here are 20 × 20: BLAS threads only add contention, so measure single-threaded.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


import argparse
from collections import Counter
from functools import partial

import numpy as np
from timing import call_times, median_time, out_argument, report

from dreps_gym import Gaussian, cluster_samples, update_policy
from dreps_gym.adaptation import PAPER_FIT, FitRule
from envs.multimodal import MultimodalEnv

PAPER_CLUSTERING_SECONDS = 0.52
#: Independent batches timed: the number of clusters found and the guard's path vary between them.
N_PROBLEMS = 10


def update_problem(dim: int = 20, n: int = 50, seed: int = 0) -> tuple[Gaussian, np.ndarray, np.ndarray]:
    """A policy and one batch of a multi-modal reward in ``dim`` dimensions (the bottle task's size)."""
    rng = np.random.default_rng(seed)
    policy = Gaussian(np.zeros(dim), np.eye(dim))
    thetas = policy.sample(n, rng)
    optima = rng.normal(scale=1.5, size=(3, dim))
    rewards = -np.min(np.linalg.norm(thetas[:, None] - optima[None], axis=2), axis=1)
    return policy, thetas, rewards


def _pooled_median(functions: list, repeats: int) -> float:
    """Median over all timed calls of all ``functions`` (one per problem), in seconds."""
    return float(np.median([t for function in functions for t in call_times(function, repeats)]))


def main() -> None:
    problems = [update_problem(seed=seed) for seed in range(N_PROBLEMS)]

    def dreps_update(
        policy: Gaussian, thetas: np.ndarray, rewards: np.ndarray, fit_rule: FitRule = PAPER_FIT
    ) -> dict:
        low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=4, n_high=1)
        return update_policy(thetas, rewards, policy, low=low, high=high, nu_min=0.002, fit_rule=fit_rule)[1]

    infos = [dreps_update(*problem) for problem in problems]
    dreps_s = _pooled_median([partial(dreps_update, *problem) for problem in problems], 50)
    improved = FitRule(rate="ess")  # the default of the dreps strategy (variant="improved")
    improved_s = _pooled_median([partial(dreps_update, *p, fit_rule=improved) for p in problems], 50)
    strategy_s = _pooled_median([partial(_strategy_tell, *p) for p in problems], 50)
    cluster_s = _pooled_median(
        [
            partial(cluster_samples, thetas, rewards, policy, n_clusters=6, n_low=4, n_high=1)
            for policy, thetas, rewards in problems
        ],
        50,
    )
    reps_s = _pooled_median(
        [partial(update_policy, thetas, rewards, policy) for policy, thetas, rewards in problems], 100
    )
    env = MultimodalEnv()
    batch = np.random.default_rng(0).normal(size=(1_000_000, 2))
    eval_s = median_time(lambda: env.evaluate_batch(batch), 5)
    guards = Counter(info["guard"] for info in infos)
    print(
        f"{N_PROBLEMS} batches (seeds 0–{N_PROBLEMS - 1}); clusters per update: "
        f"{np.mean([i['n_low'] for i in infos]):.1f} repulsive, {np.mean([i['n_high'] for i in infos]):.1f} "
        f"attractive; guard: {dict(guards)}\n"
    )
    print("| measurement (N=50, D=20) | median | target |")
    print("|---|---|---|")
    print(f"| DREPS update (clustering + dual + WMLE + guard) | {dreps_s * 1e3:.3f} ms | ≤ 2 ms |")
    print(f"| DREPS update, improved fit (core only) | {improved_s * 1e3:.3f} ms | ≤ 2 ms |")
    print(
        f"| DREPS strategy `tell`, the default (+ reuse weights, step-size path) | {strategy_s * 1e3:.3f} ms "
        "| ≤ 2 ms |"
    )
    print(
        f"| clustering alone (both passes) | {cluster_s * 1e3:.3f} ms "
        f"| paper 520 ms in MATLAB: {PAPER_CLUSTERING_SECONDS / cluster_s:,.0f}× faster |"
    )
    print(f"| REPS update (dual + WMLE + guard) | {reps_s * 1e3:.3f} ms | ≤ 0.5 ms |")
    print(f"| DREPS / REPS update time | {dreps_s / reps_s:.1f}× | |")
    print(f"| Multimodal2D batched evaluation | {1e6 / eval_s / 1e6:.2f} M θ/s | ≥ 1 M θ/s |")


def _strategy_tell(policy: Gaussian, thetas: np.ndarray, rewards: np.ndarray) -> dict:
    """One ``tell`` of the default ``dreps`` strategy (improved: rate + step-size path), no reuse."""
    from trainers.strategies import make_strategy

    strategy = make_strategy("dreps", policy.mean, policy.cov, seed=0, n_reuse=0)
    return strategy.tell(thetas, rewards)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    out_argument(parser)
    with report(parser.parse_args().out):
        main()
