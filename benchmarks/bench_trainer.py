"""Cost of the trainer: overhead per update over the bare ask/tell loop, and SubprocVecEnv speed-up.

1. Overhead: the 2-D multimodal task, N = 100 rollouts, 40 updates, reps / ndreps / dreps. The bare loop is
   ``ask -> env.unwrapped.evaluate_batch -> tell``; the trainer adds callbacks (``on_step`` per rollout),
   the reward of the policy mean, logging and the learn() setup. Both runs are the same run (same seed),
   so the difference is the trainer alone. Timed in CPU seconds of this process (``time.process_time``),
   which other processes on a shared machine disturb far less than wall time. Target: <= 10 % with the
   default settings.
2. Parallelism: a slow env (each rollout sleeps ``--delay`` seconds) trained with ``n_envs=1`` and
   ``n_envs=2`` (SubprocVecEnv), once without a batched path (the VecEnv is stepped, one rollout per
   worker per step) and once with one (each worker evaluates half the batch). Only ``learn`` is timed
   (not the worker start-up). Target: >= 1.7x.

    python benchmarks/bench_trainer.py [--repeats 5] [--delay 0.01] [--out docs/results/speed/trainer.md]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

# Tiny matrices: threaded BLAS only spins and makes CPU time depend on the machine's load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

import dreps_gym  # noqa: E402, F401  (registers the ids)
from envs.episodic import BatchInfo, EpisodicEnv  # noqa: E402
from trainers import EpisodicTrainer  # noqa: E402
from trainers.strategies import make_strategy  # noqa: E402

ENV_ID = "dreps_gym/Multimodal2D-v0"
SLOW_ID = "bench_trainer:SlowEpisodic-v0"  # "module:id": sub-process workers import this module first
SLOW_BATCHED_ID = "bench_trainer:SlowBatchedEpisodic-v0"
N, UPDATES = 100, 40
PARAMS: dict[str, Any] = {"epsilon": 0.5, "n_reuse": 400}


class SlowEnv(EpisodicEnv):
    """A 2-D quadratic task whose rollouts take ``delay`` seconds each and that has no batched path."""

    supports_batch = False

    def __init__(self, delay: float = 0.01, render_mode: str | None = None) -> None:
        super().__init__(render_mode)
        self.action_space = spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float64)
        self.delay = delay

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        time.sleep(self.delay * len(thetas))
        return -np.sum((thetas - 1.0) ** 2, axis=1), {}


class SlowBatchedEnv(SlowEnv):
    """The same slow task with the batched path: ``n_envs=2`` splits each batch over the two workers."""

    supports_batch = True


_MODULE = __name__ if __name__ != "__main__" else "bench_trainer"
for _name, _cls in (("SlowEpisodic-v0", "SlowEnv"), ("SlowBatchedEpisodic-v0", "SlowBatchedEnv")):
    if _name not in gym.registry:
        gym.register(id=_name, entry_point=f"{_MODULE}:{_cls}")


def bare_loop_seconds(name: str, seed: int) -> float:
    """CPU seconds of the plain ask -> evaluate -> tell loop."""
    env = gym.make(ENV_ID)
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=seed, **PARAMS)
    start = time.process_time()
    for _ in range(UPDATES):
        thetas = strategy.ask(N)
        rewards, _ = env.unwrapped.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
    return time.process_time() - start


class CoreTimer:
    """Adds up the CPU time spent in the bare loop's work (ask, tell, evaluating the N rollouts).

    The trainer evaluates the batch's policy mean as row N+1 of the same call; that row's marginal cost
    (about 1/N of the call) is counted as core work here, every other trainer cost as overhead.
    """

    def __init__(self) -> None:
        self.seconds = 0.0

    def wrap(self, function: Callable[..., Any], min_batch: int | None = None) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            if min_batch is not None and len(args[0]) < min_batch:
                return function(*args, **kwargs)  # a separate small call: trainer overhead
            start = time.process_time()
            result = function(*args, **kwargs)
            self.seconds += time.process_time() - start
            return result

        return timed


def trainer_seconds(name: str, seed: int, **trainer_kwargs: Any) -> tuple[float, float]:
    """CPU seconds of ``learn`` and, inside it, of the same work the bare loop does."""
    env = gym.make(ENV_ID)
    model = EpisodicTrainer(env, strategy=name, n_rollouts=N, seed=seed, **trainer_kwargs, **PARAMS)
    core = CoreTimer()
    model.strategy.ask = core.wrap(model.strategy.ask)
    model.strategy.tell = core.wrap(model.strategy.tell)
    env.unwrapped.evaluate_batch = core.wrap(env.unwrapped.evaluate_batch, min_batch=N)
    start = time.process_time()
    model.learn(N * UPDATES)
    elapsed = time.process_time() - start
    model.logger.close()
    return elapsed, core.seconds


def overhead_table(repeats: int) -> bool:
    """Print the overhead table; True if every default-settings row meets the 10 % target.

    Two estimates: "in-run" splits one ``learn`` into the bare loop's work and the rest (robust to machine
    load, which hits both parts alike); "A/B" compares the fastest trainer run to the fastest bare run.
    """
    tb_dir = tempfile.mkdtemp(prefix="bench_trainer_tb_")
    variants: dict[str, dict[str, Any]] = {
        "default (no TensorBoard)": {},
        "TensorBoard scalars": {"tensorboard_log": tb_dir, "image_interval": 0},
        "TensorBoard + image every 10": {"tensorboard_log": tb_dir},
    }
    print(f"**Trainer overhead per update**, 2-D task, N={N}, {UPDATES} updates ({repeats} runs each):\n")
    print(
        "| strategy | settings | bare ms/update | trainer ms/update | in-run overhead | A/B overhead | pass |"
    )
    print("|---|---|---|---|---|---|---|")
    ok = True
    for name in ("reps", "ndreps", "dreps"):
        for label, kwargs in variants.items():
            bare, runs = [], []
            for rep in range(repeats):  # interleaved, so machine load hits both alike
                bare.append(bare_loop_seconds(name, seed=rep))
                runs.append(trainer_seconds(name, seed=rep, **kwargs))
            totals, cores = np.array(runs).T
            in_run = float(np.median(totals / cores)) - 1.0
            a_b = float(totals.min() / min(bare)) - 1.0
            default = not kwargs
            passed = in_run <= 0.10
            ok &= passed or not default
            verdict = ("pass" if passed else "FAIL") if default else "(info)"
            row = [
                name,
                label,
                f"{1e3 * min(bare) / UPDATES:.2f}",
                f"{1e3 * totals.min() / UPDATES:.2f}",
                f"{100 * in_run:+.1f} %",
                f"{100 * a_b:+.1f} %",
                verdict,
            ]
            print("| " + " | ".join(row) + " |")
    return ok


def subproc_speedup(delay: float, repeats: int) -> bool:
    """Print the SubprocVecEnv speed-ups (stepped and batched envs); True if both are >= 1.7x."""
    n, updates = 40, 3
    print(f"\n**SubprocVecEnv**, slow env ({1e3 * delay:.0f} ms per rollout), N={n}, {updates} updates:\n")
    print("| env | n_envs=1 learn() s | n_envs=2 learn() s | speed-up | target >= 1.7x |")
    print("|---|---|---|---|---|")
    ok = True
    for env_id, label in (
        (SLOW_ID, "no batched path: one rollout per worker per step"),
        (SLOW_BATCHED_ID, "batched path: the batch split over the workers"),
    ):
        times: dict[int, float] = {}
        for n_envs in (1, 2):
            model = EpisodicTrainer(
                env_id, strategy="reps", n_rollouts=n, seed=0, n_envs=n_envs, env_kwargs={"delay": delay}
            )
            best = np.inf
            for _ in range(repeats):
                start = time.perf_counter()
                model.learn(n * updates)
                best = min(best, time.perf_counter() - start)
            model.get_env().close()
            times[n_envs] = best
        speedup = times[1] / times[2]
        passed = speedup >= 1.7
        ok &= passed
        print(
            f"| {label} | {times[1]:.3f} | {times[2]:.3f} | {speedup:.2f}x | {'pass' if passed else 'FAIL'} |"
        )
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--delay", type=float, default=0.01, help="seconds per rollout of the slow env")
    parser.add_argument("--out", type=Path, help="also write the printed Markdown here (docs/results/...)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # workers import bench_trainer by name
    from timing import report

    with report(args.out):
        ok = overhead_table(args.repeats)
        ok &= subproc_speedup(args.delay, max(1, args.repeats // 2))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
