"""Gymnasium control tasks through the episodic wrapper: DREPS, REPS, CMA-ES (trainer) against ARS.

For every (strategy, seed) of a config in ``configs/`` this records, after each block of ``n_rollouts``
episodes, the return of the policy mean (the deterministic policy for ARS), the best sampled return so
far, the episodes and underlying env steps used, and the wall time; rows are appended to ``curves.csv``
as each run finishes (an interrupted sweep keeps what it has and ``--resume`` skips finished runs).
Then it writes ``summary.md`` (final return, episodes / env steps to the config's threshold for the
policy mean and for the best sample, wall time) and ``curves.png`` (return against episodes and
against env steps, median and inter-quartile range over seeds).

    python benchmarks/bench_gym.py mountaincar --seeds 10
    python benchmarks/bench_gym.py swimmer --seeds 5 --jobs 2
    python benchmarks/bench_gym.py --throughput        # 50 Swimmer episodes: async vector env vs sequential
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

COLUMNS = ("strategy", "seed", "update", "episodes", "env_steps", "reward", "best_sample", "wall_time")
Row = dict[str, Any]


# ---------------------------------------------------------------------------------------------- one run
def run_trainer(config: dict[str, Any], strategy: str, seed: int) -> list[Row]:
    """A REPS-family / CMA-ES / random-search run through :class:`trainers.trainer.EpisodicTrainer`."""
    from stable_baselines3.common.callbacks import BaseCallback

    from trainers.experiments.jobs import make_trainer

    started = time.perf_counter()
    rows: list[Row] = []

    class Recorder(BaseCallback):
        """Per update: the policy mean's return on that batch's episodes, env steps before the batch."""

        def __init__(self) -> None:
            super().__init__()
            self.env_steps, self.batch_steps = 0, 0
            self.best = self.best_before = -math.inf

        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            self.batch_steps += int(info["env_steps"])
            self.best = max(self.best, float(self.locals["reward"]))
            return True

        def _on_rollout_end(self) -> None:
            episodes = self.num_timesteps - self.model.rollouts_per_update
            reward = float(self.locals["policy_mean_reward"])
            rows.append(
                _row(strategy, seed, len(rows), episodes, self.env_steps, reward, self.best_before, started)
            )
            self.env_steps += self.batch_steps
            self.batch_steps = 0
            self.best_before = self.best

    model = make_trainer(config, strategy, seed)
    recorder = Recorder()
    model.learn(config["n_rollouts"] * config["updates"], callback=recorder, log_interval=0)
    final = model.policy_mean_reward()
    rows.append(
        _row(
            strategy, seed, len(rows), model.num_timesteps, recorder.env_steps, final, recorder.best, started
        )
    )
    model.get_env().close()
    return rows


def run_ars(config: dict[str, Any], strategy: str, seed: int) -> list[Row]:
    """sb3-contrib ARS on the wrapper's underlying env, same episode budget and seed."""
    from trainers.experiments.baselines import AgentJob, train_ars

    started = time.perf_counter()
    env, params = config["env"], config["strategies"][strategy]
    job = AgentJob(env["id"], env["kwargs"], config["n_rollouts"], config["updates"], seed, None, params)
    curve, steps, seconds, _ = train_ars(job)
    # ARS does not expose its candidates' returns to a callback: no best-sample column for it
    return [
        {**_row(strategy, seed, k, e, s, r, math.nan, started), "wall_time": t}
        for k, ((e, r), s, t) in enumerate(zip(curve, steps, seconds, strict=True))
    ]


def _row(
    strategy: str,
    seed: int,
    update: int,
    episodes: int,
    env_steps: int,
    reward: float,
    best: float,
    t0: float,
) -> Row:
    return {
        "strategy": strategy,
        "seed": seed,
        "update": update,
        "episodes": int(episodes),
        "env_steps": int(env_steps),
        "reward": float(reward),
        "best_sample": float(best),
        "wall_time": time.perf_counter() - t0,
    }


def run_one(config: dict[str, Any], strategy: str, seed: int) -> list[Row]:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    return (run_ars if strategy == "ars" else run_trainer)(config, strategy, seed)


# ---------------------------------------------------------------------------------------------- outputs
def read_rows(path: Path) -> list[Row]:
    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as handle:
        return [
            {**row, "seed": int(row["seed"]), "update": int(row["update"]), "episodes": int(row["episodes"]),
             "env_steps": int(row["env_steps"]), "reward": float(row["reward"]),
             "best_sample": float(row["best_sample"]), "wall_time": float(row["wall_time"])}
            for row in csv.DictReader(handle)
        ]  # fmt: skip


def append_rows(path: Path, rows: list[Row]) -> None:
    new = not path.is_file()
    with path.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        if new:
            writer.writeheader()
        writer.writerows(rows)


def runs_of(rows: list[Row]) -> dict[str, dict[int, list[Row]]]:
    runs: dict[str, dict[int, list[Row]]] = {}
    for row in rows:
        runs.setdefault(row["strategy"], {}).setdefault(row["seed"], []).append(row)
    return runs


def first_reaching(run: list[Row], key: str, threshold: float) -> tuple[float, float]:
    """(episodes, env steps) at the first point whose ``key`` reaches ``threshold`` (inf if never)."""
    for row in run:
        if row[key] >= threshold:
            return float(row["episodes"]), float(row["env_steps"])
    return math.inf, math.inf


def summary(rows: list[Row], config: dict[str, Any]) -> str:
    threshold = config.get("threshold")
    lines = [
        f"# {config['name']}: {config['env']['id']}",
        "",
        f"{config['n_rollouts']} episodes per update, {config['updates']} updates "
        f"({config['n_rollouts'] * config['updates']} episodes per run), init_std {config['init_std']}.",
        "",
        "| method | runs | final return of the mean (median [IQR]) | runs reaching | median episodes "
        "(env steps) to threshold, mean | median episodes to threshold, best sample "
        "| wall time per run (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, seeds in runs_of(rows).items():
        finals = np.array([run[-1]["reward"] for run in seeds.values()])
        q1, med, q3 = np.percentile(finals, [25, 50, 75])
        wall = np.mean([run[-1]["wall_time"] for run in seeds.values()])
        if threshold is None:
            reach, to_mean, to_best = "–", "–", "–"
        else:
            mean_hits = [first_reaching(run, "reward", threshold) for run in seeds.values()]
            best_hits = [first_reaching(run, "best_sample", threshold)[0] for run in seeds.values()]
            reach = f"{sum(math.isfinite(e) for e, _ in mean_hits)}/{len(mean_hits)}"
            to_mean = (
                f"{_fmt(np.median([e for e, _ in mean_hits]))} ({_fmt(np.median([s for _, s in mean_hits]))})"
            )
            to_best = "–" if name.startswith("ars") else _fmt(float(np.median(best_hits)))
        lines.append(
            f"| {name} | {len(seeds)} | {med:.1f} [{q1:.1f}, {q3:.1f}] | {reach} | {to_mean} | {to_best} "
            f"| {wall:.1f} |"
        )
    return "\n".join([*lines, ""])


def _fmt(value: float) -> str:
    return "∞" if not math.isfinite(value) else f"{value:g}"


def plot(rows: list[Row], config: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for name, seeds in runs_of(rows).items():
        length = min(len(run) for run in seeds.values())
        rewards = np.array([[row["reward"] for row in run[:length]] for run in seeds.values()])
        q1, med, q3 = np.percentile(rewards, [25, 50, 75], axis=0)
        for axis, key in zip(axes, ("episodes", "env_steps"), strict=True):
            x = np.median([[row[key] for row in run[:length]] for run in seeds.values()], axis=0)
            (line,) = axis.plot(x, med, label=f"{name} ({len(seeds)} seeds)")
            axis.fill_between(x, q1, q3, color=line.get_color(), alpha=0.2)
    for axis, label in zip(axes, ("episodes", "env steps"), strict=True):
        if config.get("threshold") is not None:
            axis.axhline(config["threshold"], color="k", linestyle=":")
        axis.set(xlabel=label, title=f"{config['name']}: return of the policy mean (median, IQR)")
    axes[0].set_ylabel("return")
    axes[0].legend(fontsize="small")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


# ---------------------------------------------------------------------------------------------- sweeps
def sweep(
    config_name: str, out: Path, seeds: int, jobs: int, strategies: list[str] | None, run: bool = True
) -> None:
    """Run the missing (strategy, seed) pairs (unless ``run`` is False), then write the report."""
    from joblib import Parallel, delayed

    from trainers.experiments.config import load_config

    config = load_config(ROOT / "configs" / f"{config_name}.yaml")
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "curves.csv"
    done = {(r["strategy"], r["seed"]) for r in read_rows(csv_path)}
    names = strategies or list(config["strategies"])
    tasks = [(name, seed) for name in names for seed in range(seeds) if (name, seed) not in done and run]
    started = time.perf_counter()
    runner = Parallel(n_jobs=jobs, return_as="generator_unordered")
    for rows in runner(delayed(run_one)(config, name, seed) for name, seed in tasks):
        append_rows(csv_path, rows)
        print(f"{rows[0]['strategy']} seed {rows[0]['seed']}: final {rows[-1]['reward']:.1f}", flush=True)
    rows = read_rows(csv_path)
    (out / "summary.md").write_text(summary(rows, config), encoding="utf-8")
    plot(rows, config, out / "curves.png")
    print(summary(rows, config))
    print(f"{len(tasks)} runs in {time.perf_counter() - started:.0f} s; load average {os.getloadavg()}")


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
    parser.add_argument("config", nargs="?", help="config name in configs/ (mountaincar, swimmer, ...)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--strategies", nargs="*", default=None)
    parser.add_argument("--out", type=Path, default=None, help="output (default docs/results/gym/NAME)")
    parser.add_argument("--throughput", action="store_true", help="measure the vector-env speed-up instead")
    parser.add_argument("--repeats", type=int, default=3, help="throughput: best of this many timings")
    parser.add_argument("--report", action="store_true", help="only re-write summary.md and curves.png")
    args = parser.parse_args()
    if args.throughput:
        print(throughput(repeats=args.repeats))
        return
    if not args.config:
        parser.error("give a config name or --throughput")
    sweep(
        args.config,
        args.out or ROOT / "docs" / "results" / "gym" / args.config,
        args.seeds,
        args.jobs,
        args.strategies,
    )


if __name__ == "__main__":
    main()
