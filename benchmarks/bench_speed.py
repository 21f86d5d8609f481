"""Speed of the core and of what a user gets: one DREPS update (clustering + dual + fit + guard) and one
REPS update for N = 50, D = 20; the default ``dreps`` strategy's whole ``tell`` in its steady state (the
default reuse of 4N = 200 earlier rollouts, the step-size path) at D = 20 and at D = 300 (the diagonal
covariance model), each beside pycma's ``tell`` at the same population in the same process; batched
Multimodal2D evaluation. The D = 20 ``tell`` is timed on two rewards: the smooth distance to the nearest
of three optima, and a stepped Rastrigin (whole levels of a shifted Rastrigin function), on which the
repulsive clusters are found at every update and the KL guard backs off often; how active the clusters
were is printed. Each ``tell`` figure is the process's CPU time, the median over 40 updates of the
fastest of 3 replays of the same seeded run (a shared machine's load then moves it little). Targets: the
core DREPS update ≤ 2 ms, REPS ≤ 0.5 ms (median over all calls on 10 independent batches), ≥ 10⁶ θ/s;
the default ``tell`` ≤ 2 × pycma's at N = 50, D = 20 on both rewards and ≤ 20 ms at D = 300. The paper's
clustering alone took 0.52 s in MATLAB; its ratio to ours is printed.

    python benchmarks/bench_speed.py [--out docs/results/speed/core.md]
"""

from __future__ import annotations

import os

# Matrices here are 20 × 20: BLAS threads only add contention, so measure single-threaded.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


import time
from collections import Counter
from collections.abc import Callable
from functools import partial

import numpy as np
from timing import call_times, median_time, run_report

from dreps_gym import Gaussian, cluster_samples, update_policy
from dreps_gym.adaptation import PAPER_FIT, FitRule
from envs.multimodal import MultimodalEnv

PAPER_CLUSTERING_SECONDS = 0.52
#: Independent batches timed: the number of clusters found and the guard's path vary between them.
N_PROBLEMS = 10
#: Replays of each timed ``tell`` sequence (see :func:`_steady_tell`).
TELL_REPEATS = 3
#: ``(thetas, optima) -> rewards``: how a timed ``tell``'s batch is scored.
Reward = Callable[[np.ndarray, np.ndarray], np.ndarray]


def nearest_optimum_reward(thetas: np.ndarray, optima: np.ndarray) -> np.ndarray:
    """Minus the distance to the nearest of ``optima``: smooth away from the borders of the basins."""
    return -np.min(np.linalg.norm(thetas[:, None] - optima[None], axis=2), axis=1)


def stepped_rastrigin_reward(thetas: np.ndarray, optima: np.ndarray) -> np.ndarray:
    """Minus the whole part of Rastrigin's function about ``optima[0]``: a multi-modal staircase.

    Many rollouts tie, the worst lie apart from the rest, and the repulsive clusters are non-empty at
    every update: the dual has its most multipliers and the KL guard re-solves it most often here.
    """
    shifted = thetas - optima[0]
    rastrigin = 10.0 * shifted.shape[1] + (shifted * shifted - 10.0 * np.cos(2.0 * np.pi * shifted)).sum(1)
    return -np.floor(rastrigin)


def update_problem(dim: int = 20, n: int = 50, seed: int = 0) -> tuple[Gaussian, np.ndarray, np.ndarray]:
    """A policy and one batch of a multi-modal reward in ``dim`` dimensions (the bottle task's size)."""
    rng = np.random.default_rng(seed)
    policy = Gaussian(np.zeros(dim), np.eye(dim))
    thetas = policy.sample(n, rng)
    optima = rng.normal(scale=1.5, size=(3, dim))
    return policy, thetas, nearest_optimum_reward(thetas, optima)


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
    strategy_s, _ = _steady_tell("dreps", 20)
    cma_s, _ = _steady_tell("cmaes", 20)
    stepped_s, stepped_infos = _steady_tell("dreps", 20, reward=stepped_rastrigin_reward)
    stepped_cma_s, _ = _steady_tell("cmaes", 20, reward=stepped_rastrigin_reward)
    large_s, _ = _steady_tell("dreps", 300)
    large_cma_s, _ = _steady_tell("cmaes", 300, {"cma_options": {"CMA_diagonal": True}})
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
        f"| `dreps` strategy `tell` with the user's defaults (reuse 4N = 200, step-size path) "
        f"| {strategy_s * 1e3:.3f} ms | ≤ 2 × pycma |"
    )
    print(f"| pycma `tell`, population 50, same process | {cma_s * 1e3:.3f} ms | |")
    print(f"| ratio of the two | {strategy_s / cma_s:.1f}× | ≤ 2× |")
    print(
        f"| `dreps` `tell`, stepped Rastrigin (clusters active: {_cluster_activity(stepped_infos)}) "
        f"| {stepped_s * 1e3:.3f} ms | ≤ 2 × pycma |"
    )
    print(f"| pycma `tell` on the stepped Rastrigin, population 50 | {stepped_cma_s * 1e3:.3f} ms | |")
    print(f"| ratio of the two | {stepped_s / stepped_cma_s:.1f}× | ≤ 2× |")
    print(f"| `dreps` `tell`, D = 300 (diagonal model), user defaults | {large_s * 1e3:.3f} ms | ≤ 20 ms |")
    print(f"| pycma `tell` with `CMA_diagonal`, D = 300, population 50 | {large_cma_s * 1e3:.3f} ms | |")
    print(
        f"| clustering alone (both passes) | {cluster_s * 1e3:.3f} ms "
        f"| paper 520 ms in MATLAB: {PAPER_CLUSTERING_SECONDS / cluster_s:,.0f}× faster |"
    )
    print(f"| REPS update (dual + WMLE + guard) | {reps_s * 1e3:.3f} ms | ≤ 0.5 ms |")
    print(f"| DREPS / REPS update time | {dreps_s / reps_s:.1f}× | |")
    print(f"| Multimodal2D batched evaluation | {1e6 / eval_s / 1e6:.2f} M θ/s | ≥ 1 M θ/s |")


def _cluster_activity(infos: list[dict]) -> str:
    """How often the timed updates found repulsive clusters and how often the accepted dual pushed
    away from them (ν > 0), with the mean numbers of clusters and the guard's rungs."""
    found = sum(bool(info["clusters_low"]) for info in infos)
    pushed = sum(float(np.sum(info["nu"])) > 0.0 for info in infos)
    low = np.mean([len(info["clusters_low"]) for info in infos])
    high = np.mean([len(info["clusters_high"]) for info in infos])
    guards = ", ".join(f"{k} {v}" for k, v in Counter(info["guard"] for info in infos).most_common())
    return (
        f"repulsors found in {found}/{len(infos)} updates, ν > 0 in {pushed}; {low:.1f} repulsive, "
        f"{high:.1f} attractive per update; guard: {guards}"
    )


def _steady_tell(
    name: str,
    dim: int,
    params: dict | None = None,
    n: int = 50,
    updates: int = 40,
    reward: Reward = nearest_optimum_reward,
    repeats: int = TELL_REPEATS,
) -> tuple[float, list[dict]]:
    """Median CPU time of a strategy's ``tell`` over ``updates`` updates of ``n`` rollouts on a
    multi-modal ``reward``, after 8 untimed updates (the reuse buffer full, the step-size path running),
    and the timed updates' info dicts. pycma's ``tell`` is timed on the same reward at population ``n``.

    CPU time, not wall time: on a shared machine a ``tell`` of a few milliseconds waits for the cores
    most of its wall time (at a load of 10 on 2 cores, 5 ms of work took 35 ms), while pycma's 1 ms
    often fits in one time slice; on an idle machine the two are the same (single-threaded BLAS). The
    seeded run is replayed ``repeats`` times and each update counts with its fastest replay, so that a
    replay disturbed by another process (caches, frequency) loses only that update's time."""
    runs = [_timed_tells(name, dim, params, n, updates, reward) for _ in range(repeats)]
    fastest = np.min([times for times, _ in runs], axis=0)
    return float(np.median(fastest)), runs[0][1]


def _timed_tells(
    name: str, dim: int, params: dict | None, n: int, updates: int, reward: Reward
) -> tuple[np.ndarray, list[dict]]:
    """One seeded run of :func:`_steady_tell`: the wall time and the info of each timed ``tell``."""
    from trainers.strategies import make_strategy

    rng = np.random.default_rng(0)
    optima = rng.normal(scale=1.5, size=(3, dim))
    population = {"popsize": n} if name == "cmaes" else {}
    strategy = make_strategy(name, np.zeros(dim), np.eye(dim), seed=0, **population, **(params or {}))
    times, infos = [], []
    for update in range(8 + updates):
        thetas = strategy.ask(n)
        rewards = reward(thetas, optima)
        start = time.process_time()
        info = strategy.tell(thetas, rewards)
        if update >= 8:
            times.append(time.process_time() - start)
            infos.append(info)
    return np.array(times), infos


if __name__ == "__main__":
    run_report(__doc__, main)
