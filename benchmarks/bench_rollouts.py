"""Episodes per second of one ``learn()`` on each rollout backend: local, vector (processes) and ray (actors).

DREPS trains a linear policy on Hopper-v5 with the table's defaults (``configs/hyperparams/gym.yml``: N =
16 θ per update, init_std 0.1) for ``--updates`` updates on each backend with the same seed; the workers
are started before the clock starts (Ray's start-up and each actor's env are a one-off cost of a run).
The rate is episodes (and env steps) of the timed ``learn`` per wall second, best of ``--repeats``
alternating rounds; the final policy means must be equal on every backend (same seed, same numbers).
Early Hopper episodes end after a few dozen steps (the hopper falls), so a batch is little work next to
the update and the round trips; ``--warm-up U`` first trains U updates in-process and times updates
U + 1 .. U + ``--updates`` from that saved model on each backend, where episodes are longer.

    nice -n 10 flock /work/locks/heavy.lock python benchmarks/bench_rollouts.py --workers 2 \
        --out docs/results/gym/rollout_backends.md

On a cluster the same code runs with ``ray.init(address=...)`` (or ``RAY_ADDRESS``) before it: the actors
are placed one per CPU anywhere in the cluster, so the rate grows with the actors until one update's N + 1
episodes no longer fill them (then raise N, or give each actor more than one episode per θ).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

BACKENDS = ("local", "vector", "ray")


def make_model(env_id: str, backend: str, workers: int, seed: int, start: Path | None) -> Any:
    """A DREPS trainer with the table's defaults, fresh or continuing the model file ``start``."""
    from trainers.experiments.zoo import zoo_config
    from trainers.trainer import EpisodicTrainer

    config, _ = zoo_config(env_id, "dreps")
    where = {"rollout_backend": backend, "rollout_workers": workers}
    if start is not None:
        return EpisodicTrainer.load(start, env=config["env"]["id"], **where)
    return EpisodicTrainer(
        config["env"]["id"],
        strategy="dreps",
        n_rollouts=config["n_rollouts"],
        init_std=config["init_std"],
        seed=seed,
        env_kwargs=config["env"]["kwargs"],
        **where,
        **config["strategies"]["dreps"],
    )


def warm_up(env_id: str, updates: int, seed: int, path: Path) -> None:
    """Train ``updates`` updates in-process and save the model: the timed runs continue from it."""
    model = make_model(env_id, "local", 1, seed, None)
    model.learn(updates * model.n_rollouts)
    model.save(path)
    model.env.close()


def one_run(
    env_id: str, backend: str, workers: int, updates: int, seed: int, start: Path | None = None
) -> dict[str, Any]:
    """Train ``updates`` updates on ``backend``; the rate of the timed part and the final policy mean."""
    model = make_model(env_id, backend, workers, seed, start)
    steps = [0]
    first = model.num_timesteps, model.n_updates
    try:
        model.policy_mean_reward()  # starts the workers (and their envs) outside the timing
        from stable_baselines3.common.callbacks import BaseCallback

        class Steps(BaseCallback):
            def _on_step(self) -> bool:
                steps[0] += int(self.locals["infos"][0]["env_steps"])
                return True

        started = time.perf_counter()
        model.learn(updates * model.n_rollouts, callback=Steps(), reset_num_timesteps=start is None)
        seconds = time.perf_counter() - started
    finally:
        model.env.close()
    # the policy mean rides along with every batch: one more episode per update
    episodes = model.num_timesteps - first[0] + model.n_updates - first[1]
    return {
        "backend": backend,
        "seconds": seconds,
        "episodes_per_s": episodes / seconds,
        "steps_per_s": steps[0] / seconds,
        "mean": model.strategy.mean.copy(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS), choices=BACKENDS)
    parser.add_argument(
        "--warm-up",
        type=int,
        default=0,
        metavar="U",
        help="first train U updates in-process; the timed runs continue from there (longer episodes)",
    )
    parser.add_argument(
        "--warm-file", type=Path, help="keep the warmed-up model here (reused when it holds U updates)"
    )
    parser.add_argument("--out", type=Path, help="also write the table (a Markdown fragment) here")
    args = parser.parse_args()
    import ray

    ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    best: dict[str, dict[str, Any]] = {}
    start = None
    if args.warm_up:
        start = args.warm_file or Path(tempfile.mkdtemp()) / "warm.zip"
        if not (
            start.is_file() and make_model(args.env, "local", 1, args.seed, start).n_updates == args.warm_up
        ):
            warm_up(args.env, args.warm_up, args.seed, start)
    for _ in range(args.repeats):
        for backend in args.backends:
            run = one_run(args.env, backend, args.workers, args.updates, args.seed, start)
            if backend not in best or run["seconds"] < best[backend]["seconds"]:
                best[backend] = run
    reference = best[args.backends[0]]
    phase = f"updates {args.warm_up + 1}–{args.warm_up + args.updates}" if args.warm_up else "the first "
    phase += "" if args.warm_up else f"{args.updates} updates"
    lines = [
        f"{args.env}, DREPS with the table's defaults, {phase} of a run, seed {args.seed}, "
        f"{args.workers} workers, best of {args.repeats} rounds (load average {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores at the end, the shared lock held):",
        "",
        "| backend | episodes/s | env steps/s | speed-up over local | same final policy mean as local |",
        "|---|---|---|---|---|",
    ]
    for backend, run in best.items():
        same = "yes" if np.array_equal(run["mean"], reference["mean"]) else "NO"
        lines.append(
            f"| {backend} | {run['episodes_per_s']:.1f} | {run['steps_per_s']:,.0f} | "
            f"{reference['seconds'] / run['seconds']:.2f}× | {same} |"
        )
    text = "\n".join([*lines, ""])
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
