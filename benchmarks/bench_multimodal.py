"""The paper's 2-D result (Fig. 5, 7): updates until the policy mean is within 5 % of the optimum reward.

Runs REPS, nDREPS and DREPS with the paper's settings (N = 100 rollouts per update, reuse ≤ 400,
μ0 = 0, Σ0 = I, ε = 0.5, ξ = 5, χ = 2ε) over many seeds, for both reuse weightings (the
importance-sampling mixture, our default, and plain reuse, p = q), then the same with N = 20
(reuse ≤ 80). Prints one Markdown table: median updates to the threshold (∞ = not within the budget),
the number of unsolved seeds, and the median number of rollouts.

    python benchmarks/bench_multimodal.py            # 20 seeds, 40 updates (a few minutes on 2 cores)
    python benchmarks/bench_multimodal.py --seeds 50
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from joblib import Parallel, delayed

from envs.multimodal import MultimodalEnv
from trainers.strategies import make_strategy

STRATEGY_NAMES = ("reps", "ndreps", "dreps")


def updates_to_threshold(
    name: str, seed: int, n_rollouts: int, n_reuse: int, updates: int, weighting: str
) -> float:
    """1-based index of the first update whose policy mean is within 5 % of the optimum (inf if none)."""
    env = MultimodalEnv()
    threshold = 1.05 * env.optimum_reward
    strategy = make_strategy(
        name, np.zeros(2), np.eye(2), seed=seed, n_reuse=n_reuse, reuse_weighting=weighting
    )
    for update in range(1, updates + 1):
        thetas = strategy.ask(n_rollouts)
        rewards, _ = env.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
        if env.evaluate_batch(strategy.mean)[0][0] >= threshold:
            return float(update)
    return float("inf")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--updates", type=int, default=40)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print("| N | reuse | weighting | strategy | median updates | unsolved | median rollouts |")
    print("|---|---|---|---|---|---|---|")
    started = time.perf_counter()
    for n_rollouts, n_reuse in ((100, 400), (20, 80)):
        for weighting in ("mixture", "none"):
            medians = {}
            for name in STRATEGY_NAMES:
                hits = np.array(
                    Parallel(n_jobs=args.jobs)(
                        delayed(updates_to_threshold)(
                            name, seed, n_rollouts, n_reuse, args.updates, weighting
                        )
                        for seed in range(args.seeds)
                    )
                )
                medians[name] = float(np.median(hits))
                print(
                    f"| {n_rollouts} | {n_reuse} | {weighting} | {name} | {medians[name]:g} "
                    f"| {int(np.isinf(hits).sum())}/{args.seeds} | {medians[name] * n_rollouts:g} |",
                    flush=True,
                )
            ratio = medians["reps"] / medians["dreps"]
            print(f"| {n_rollouts} | {n_reuse} | {weighting} | REPS/DREPS | {ratio:.2f} | | |", flush=True)
    print(
        f"\nwall time {time.perf_counter() - started:.0f} s, {args.seeds} seeds, "
        f"budget {args.updates} updates"
    )


if __name__ == "__main__":
    main()
