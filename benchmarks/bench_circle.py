"""``dreps_gym/WamCircle-v0``: rollout speed, and REPS vs DREPS on the paper's uni-modal task (Fig. 12).

Prints
  * ms per rollout (DMP + FK + cost) in batches of 50, and how that splits (target <= 1 ms);
  * for each strategy of ``configs/circle.yaml``: the cost of the policy mean after every 5 updates
    (mean over seeds), the final cost, its reduction from the demonstration's cost (θ = 0), and the
    ratio of DREPS' final cost to REPS' (targets: both reductions >= 50 %, ratio within 1 ± 0.1).

    python benchmarks/bench_circle.py [--seeds 10] [--jobs 2] [--updates 60]
        [--set dreps.epsilon=1.0] [--env wrist_scale=0.04]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one core per process, stable timings

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_time  # noqa: E402

from envs.wam.circle import WamCircleEnv, wrist_positions  # noqa: E402
from trainers.strategies import make_strategy  # noqa: E402

BATCH = 50
#: Targets: both strategies cut the cost by at least this fraction ...
MIN_REDUCTION = 0.5
#: ... and end within this relative distance of each other.
MAX_RELATIVE_GAP = 0.1


def bench_speed(env_kwargs: dict[str, Any]) -> dict[str, float]:
    """Milliseconds per rollout in batches of :data:`BATCH`: all, and the DMP and FK parts alone."""
    env = WamCircleEnv(**env_kwargs)
    thetas = np.random.default_rng(0).normal(size=(BATCH, env.param_dim))
    env.evaluate_batch(thetas)
    joints, _ = env.joint_trajectories(thetas)
    per_rollout = 1e3 / BATCH
    return {
        "total": best_time(lambda: env.evaluate_batch(thetas), 30) * per_rollout,
        "dmp": best_time(lambda: env.joint_trajectories(thetas), 30) * per_rollout,
        "fk": best_time(lambda: wrist_positions(joints), 30) * per_rollout,
    }


def learning_curve(job: tuple[str, dict[str, Any], int, dict[str, Any], dict[str, Any]]) -> np.ndarray:
    """Cost of the policy mean before the first and after every update of one run, ``(updates + 1,)``."""
    name, params, seed, env_kwargs, schedule = job
    env = WamCircleEnv(**env_kwargs)
    dim = env.param_dim
    strategy = make_strategy(
        name, np.zeros(dim), schedule["init_std"] ** 2 * np.eye(dim), seed=seed, **params
    )
    costs = [-env.evaluate_batch(strategy.mean)[0][0]]
    for _ in range(schedule["updates"]):
        thetas = strategy.ask(schedule["n_rollouts"])
        rewards, _ = env.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
        costs.append(-env.evaluate_batch(strategy.mean)[0][0])
    env.close()
    return np.asarray(costs)


def compare(
    config: dict[str, Any], seeds: int, jobs: int, env_kwargs: dict[str, Any]
) -> dict[str, np.ndarray]:
    """``{strategy: (seeds, updates + 1) costs}`` for every strategy of the config."""
    schedule = {key: config[key] for key in ("n_rollouts", "updates")}
    schedule["init_std"] = float(config.get("init_std", 1.0))
    work = [
        (name, params or {}, seed, env_kwargs, schedule)
        for name, params in config["strategies"].items()
        for seed in range(seeds)
    ]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            curves = list(pool.map(learning_curve, work))
    else:
        curves = [learning_curve(job) for job in work]
    return {
        name: np.array([c for (n, *_), c in zip(work, curves, strict=True) if n == name])
        for name in config["strategies"]
    }


def report_learning(results: dict[str, np.ndarray], initial: float) -> bool:
    """Print the curves and the verdict; True when every target is met."""
    names = list(results)
    updates = results[names[0]].shape[1] - 1
    marks = list(range(0, updates + 1, 5)) + ([updates] if updates % 5 else [])
    print(f"\ncost of the policy mean (mean over {results[names[0]].shape[0]} seeds); θ = 0: {initial:.5f}")
    print("update  " + "  ".join(f"{name:>9}" for name in names))
    for k in marks:
        print(f"{k:6d}  " + "  ".join(f"{results[name][:, k].mean():9.5f}" for name in names))
    met = True
    finals = {}
    for name in names:
        final = results[name][:, -1]
        finals[name] = final.mean()
        reduction = 1.0 - final.mean() / initial
        worst = 1.0 - final.max() / initial
        met &= reduction >= MIN_REDUCTION
        print(
            f"{name:>6}: final {final.mean():.5f} ± {final.std():.5f} (seeds' sd), "
            f"reduction {100 * reduction:.1f} % (worst seed {100 * worst:.1f} %)"
        )
    if {"reps", "dreps"} <= set(finals):
        ratio = finals["dreps"] / finals["reps"]
        met &= abs(ratio - 1.0) <= MAX_RELATIVE_GAP
        print(f"final cost ratio DREPS / REPS: {ratio:.3f}")
    print(
        f"targets (reduction >= {100 * MIN_REDUCTION:.0f} %, ratio within 1 ± {MAX_RELATIVE_GAP}): "
        + ("met" if met else "NOT met")
    )
    return met


def _parse_assignments(items: list[str]) -> list[tuple[str, Any]]:
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"expected key=value, got {item!r}")
        pairs.append((key, yaml.safe_load(value)))
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--config", default=str(ROOT / "configs" / "circle.yaml"))
    parser.add_argument("--seeds", type=int, default=10, help="learning runs per strategy (config: 50)")
    parser.add_argument("--updates", type=int, default=None, help="policy updates (config: 30)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for the learning runs")
    parser.add_argument("--set", action="append", default=[], help="strategy.param=value override")
    parser.add_argument("--env", action="append", default=[], help="env kwarg=value override")
    parser.add_argument("--speed-only", action="store_true")
    args = parser.parse_args()

    config = yaml.safe_load(Path(args.config).read_text(encoding="utf-8"))
    if args.updates is not None:
        config["updates"] = args.updates
    env_kwargs = dict(config["env"].get("kwargs") or {})
    env_kwargs.update(_parse_assignments(args.env))
    # This script compares REPS and DREPS; the config's baselines run through `dreps_gym compare`.
    config["strategies"] = {k: v for k, v in config["strategies"].items() if k in ("reps", "dreps")}
    for key, value in _parse_assignments(args.set):
        strategy, _, param = key.partition(".")
        config["strategies"].setdefault(strategy, {})[param] = value

    speed = bench_speed(env_kwargs)
    print(
        f"rollout, batches of {BATCH}: {speed['total']:.3f} ms per rollout (target <= 1 ms); "
        f"DMP {speed['dmp']:.3f} ms, wrist FK {speed['fk']:.3f} ms"
    )
    if args.speed_only:
        return
    initial = -WamCircleEnv(**env_kwargs).evaluate_batch(np.zeros(84))[0][0]
    start = time.perf_counter()
    results = compare(config, args.seeds, args.jobs, env_kwargs)
    print(f"({time.perf_counter() - start:.0f} s for {args.seeds} seeds x {len(results)} strategies)")
    report_learning(results, initial)


if __name__ == "__main__":
    main()
