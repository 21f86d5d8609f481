"""DREPS vs REPS on the paper's multi-modal 2-D task: learning curves (mean ± 2 std) to a PNG.

python examples/dreps_vs_reps_2d.py                 # 10 seeds × 30 updates, writes dreps_vs_reps_2d.png
python examples/dreps_vs_reps_2d.py --seeds 50 --out fig7.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from envs.multimodal import MultimodalEnv
from trainers.strategies import make_strategy


def learning_curve(name: str, seed: int, updates: int, n_rollouts: int = 100) -> np.ndarray:
    """Reward of the policy mean after each update (paper settings: N=100, reuse ≤ 400, ε=0.5)."""
    env = MultimodalEnv()
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=seed)
    curve = []
    for _ in range(updates):
        thetas = strategy.ask(n_rollouts)
        rewards, _ = env.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
        curve.append(env.evaluate_batch(strategy.mean)[0][0])
    return np.array(curve)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--out", default="dreps_vs_reps_2d.png")
    args = parser.parse_args()
    figure, axis = plt.subplots(figsize=(6, 4))
    for name, colour in (("reps", "tab:red"), ("dreps", "tab:blue")):
        curves = np.array([learning_curve(name, seed, args.updates) for seed in range(args.seeds)])
        mean, spread = curves.mean(axis=0), 2 * curves.std(axis=0)
        updates = np.arange(1, args.updates + 1)
        axis.plot(updates, mean, color=colour, label=name.upper())
        axis.fill_between(updates, mean - spread, mean + spread, color=colour, alpha=0.2)
        print(f"{name:6s}", " ".join(f"{value:.2f}" for value in mean))
    axis.axhline(MultimodalEnv().optimum_reward, color="k", linestyle=":", label="optimum")
    axis.set(xlabel="policy update (100 rollouts each)", ylabel="reward of the policy mean", ylim=(-25, -10))
    axis.legend()
    figure.tight_layout()
    figure.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
