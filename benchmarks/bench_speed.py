"""Speed of the core: one DREPS update (clustering + dual + WMLE + guard) and one REPS update for
N = 50, D = 20, and batched Multimodal2D evaluation. Targets (issue 2): DREPS ≤ 2 ms, REPS ≤ 0.5 ms
(median), ≥ 10⁶ θ/s. The paper's clustering alone took 0.52 s in MATLAB; its ratio to ours is printed.

    python benchmarks/bench_speed.py
"""

from __future__ import annotations

import os

# Matrices here are 20 × 20: BLAS threads only add contention, so measure single-threaded.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


import numpy as np
from timing import median_time

from dreps_gym import Gaussian, cluster_samples, update_policy
from envs.multimodal import MultimodalEnv

PAPER_CLUSTERING_SECONDS = 0.52


def update_problem(dim: int = 20, n: int = 50, seed: int = 0) -> tuple[Gaussian, np.ndarray, np.ndarray]:
    """A policy and one batch of a multi-modal reward in ``dim`` dimensions (the bottle task's size)."""
    rng = np.random.default_rng(seed)
    policy = Gaussian(np.zeros(dim), np.eye(dim))
    thetas = policy.sample(n, rng)
    optima = rng.normal(scale=1.5, size=(3, dim))
    rewards = -np.min(np.linalg.norm(thetas[:, None] - optima[None], axis=2), axis=1)
    return policy, thetas, rewards


def main() -> None:
    policy, thetas, rewards = update_problem()

    def dreps_update() -> None:
        low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=4, n_high=1)
        update_policy(thetas, rewards, policy, low=low, high=high, nu_min=0.002)

    def clustering() -> None:
        cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=4, n_high=1)

    def reps_update() -> None:
        update_policy(thetas, rewards, policy)

    dreps_s = median_time(dreps_update, 200)
    cluster_s = median_time(clustering, 200)
    reps_s = median_time(reps_update, 500)
    env = MultimodalEnv()
    batch = np.random.default_rng(0).normal(size=(1_000_000, 2))
    eval_s = median_time(lambda: env.evaluate_batch(batch), 5)
    print("| measurement (N=50, D=20) | median | target |")
    print("|---|---|---|")
    print(f"| DREPS update (clustering + dual + WMLE + guard) | {dreps_s * 1e3:.3f} ms | ≤ 2 ms |")
    print(
        f"| clustering alone (both passes) | {cluster_s * 1e3:.3f} ms "
        f"| paper 520 ms in MATLAB: {PAPER_CLUSTERING_SECONDS / cluster_s:,.0f}× faster |"
    )
    print(f"| REPS update (dual + WMLE + guard) | {reps_s * 1e3:.3f} ms | ≤ 0.5 ms |")
    print(f"| DREPS / REPS update time | {dreps_s / reps_s:.1f}× | |")
    print(f"| Multimodal2D batched evaluation | {1e6 / eval_s / 1e6:.2f} M θ/s | ≥ 1 M θ/s |")


if __name__ == "__main__":
    main()
