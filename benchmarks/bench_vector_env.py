"""Rollout throughput of a Gymnasium task behind the episodic wrapper: an async vector env vs in-process.

``evaluate_batch`` of 50 Swimmer-v5 episodes (1,000 steps each, a linear policy of 18 parameters) runs
once in this process and once on an async vector env of ``--workers`` processes; the rate is env steps
per wall second, best of ``--repeats`` timings, the workers started before the clock starts. Learning
curves of the Gymnasium tasks are a comparison (``python -m dreps_gym compare configs/swimmer.yaml``),
not a timing.

    python benchmarks/bench_vector_env.py --repeats 3
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def throughput(episodes: int = 50, workers: int = 2, repeats: int = 1) -> str:
    """Rate of ``episodes`` Swimmer-v5 episodes (1,000 steps each): in-process vs an async vector env."""
    import gymnasium as gym

    import dreps_gym  # noqa: F401

    thetas = np.random.default_rng(0).normal(scale=0.1, size=(episodes, 18))
    rates = {}
    for mode in (None, "async"):
        env = gym.make("dreps_gym/Swimmer-linear-v0", vectorization_mode=mode, num_workers=workers)
        env.reset(seed=0)
        env.unwrapped.evaluate_batch(thetas[:workers])  # start the workers outside the timing
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            _, info = env.unwrapped.evaluate_batch(thetas)
            best = min(best, time.perf_counter() - t0)
        rates[mode] = int(info["env_steps"].sum()) / best
        env.close()
    load = os.getloadavg()
    return (
        f"{episodes} Swimmer-v5 episodes: sequential {rates[None]:,.0f} steps/s, async vector env "
        f"({workers} workers) {rates['async']:,.0f} steps/s, speed-up {rates['async'] / rates[None]:.2f}x "
        f"(load average {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f} on {os.cpu_count()} cores)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=50, help="episodes per timing (default 50)")
    parser.add_argument("--workers", type=int, default=2, help="vector env processes (default 2)")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many timings (default 3)")
    args = parser.parse_args()
    for name in ("episodes", "workers", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    print(throughput(args.episodes, args.workers, args.repeats))


if __name__ == "__main__":
    main()
