"""The comparison runner: every strategy of a config × seeds, in parallel, to four files.

Outputs in ``out`` (DESIGN §8):

- ``tb/``: one TensorBoard run per (strategy, seed), ours and SB3's side by side;
- ``curves.csv``: ``strategy, seed, update, rollouts, reward`` — the reward of the policy mean after each
  update, update 0 being the initial policy (for SB3 agents: of the deterministic action after each block
  of ``n_rollouts`` rollouts);
- ``curves.png``: mean ± 2 std per strategy against rollouts, like the paper's Fig. 5, 7, 9, 11, 12;
- ``summary.md``: per strategy, success count (final reward ≥ the config's threshold), final reward
  mean ± std, median rollouts to the threshold, wall time.

Jobs run in separate processes through joblib (``backend="loky"``, or ``"ray"`` for a Ray cluster:
``RAY_ADDRESS`` or a local Ray).
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

QUICK_SEEDS = 2
QUICK_UPDATES = 4
CSV_COLUMNS = ("strategy", "seed", "update", "rollouts", "reward")
#: TensorBoard points every this many updates: each dump flushes the event file (1–3 ms), which over
#: thousands of short runs costs more than the updates themselves. curves.csv keeps every update.
TB_LOG_INTERVAL = 5


@dataclass
class RunResult:
    """One (strategy, seed) run: its learning curve and wall time."""

    strategy: str
    seed: int
    curve: list[tuple[int, float]]  # (rollouts so far, reward of the policy mean)
    wall_seconds: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def final_reward(self) -> float:
        return self.curve[-1][1] if self.curve else math.nan

    def rollouts_to(self, threshold: float | None) -> float:
        """Rollouts until the reward of the mean first reaches ``threshold`` (inf if never)."""
        if threshold is None:
            return math.inf
        return next((float(r) for r, value in self.curve if value >= threshold), math.inf)


# ---------------------------------------------------------------------------------------------- one job
def run_job(config: Mapping[str, Any], strategy: str, seed: int, tb_dir: str | None) -> RunResult:
    """Train ``strategy`` on the config's env with ``seed`` (in a worker process)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    started = time.perf_counter()
    params = dict(config["strategies"][strategy])
    env = config["env"]
    from trainers.baselines import SB3_AGENTS

    if strategy in SB3_AGENTS:
        from trainers.baselines import train_agent

        curve = train_agent(
            strategy, env["id"], env["kwargs"], config["n_rollouts"], config["updates"], seed, tb_dir, params
        )
    else:
        curve = _train_episodic(config, strategy, seed, tb_dir, params)
    return RunResult(strategy, seed, curve, time.perf_counter() - started)


def _train_episodic(
    config: Mapping[str, Any], strategy: str, seed: int, tb_dir: str | None, params: dict[str, Any]
) -> list[tuple[int, float]]:
    from stable_baselines3.common.callbacks import BaseCallback

    from trainers.trainer import EpisodicTrainer, importable_id

    class CurveRecorder(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.curve: list[tuple[int, float]] = []

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            # the reward of the mean of the policy that drew this batch, i.e. after the previous update
            self.curve.append(
                (self.num_timesteps - self.model.n_rollouts, float(self.locals["policy_mean_reward"]))
            )

    model = EpisodicTrainer(
        importable_id(config["env"]["id"]),
        strategy=strategy,
        n_rollouts=config["n_rollouts"],
        init_mean=config.get("init_mean"),
        init_std=config["init_std"],
        tensorboard_log=tb_dir,
        seed=seed,
        env_kwargs=config["env"]["kwargs"],
        image_interval=0,
        **params,
    )
    recorder = CurveRecorder()
    model.learn(
        config["n_rollouts"] * config["updates"],
        callback=recorder,
        log_interval=TB_LOG_INTERVAL,
        tb_log_name=f"{strategy}_seed{seed}",
    )
    final = (model.num_timesteps, model.policy_mean_reward())
    model.get_env().close()
    return [*recorder.curve, final]


# ---------------------------------------------------------------------------------------------- runner
def quick_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The config cut to a smoke test: few seeds and updates (what ``--quick`` and the tests use)."""
    quick = dict(config)
    quick["seeds"] = min(config["seeds"], QUICK_SEEDS)
    quick["updates"] = min(config["updates"], QUICK_UPDATES)
    return quick


def compare(
    config: Mapping[str, Any],
    out: str | Path,
    seeds: int | None = None,
    jobs: int = 2,
    backend: str = "loky",
    progress: bool = True,
    strategies: Iterable[str] | None = None,
) -> list[RunResult]:
    """Run every (strategy, seed) job of ``config`` and write the four outputs into ``out``."""
    from joblib import Parallel, delayed, parallel_backend

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(strategies or config["strategies"])
    unknown = sorted(set(names) - set(config["strategies"]))
    if unknown:
        raise ValueError(f"strategies not in the config: {', '.join(unknown)}")
    n_seeds = config["seeds"] if seeds is None else int(seeds)
    tasks = [(name, seed) for name in names for seed in range(n_seeds)]
    tb_dir = str(out / "tb")
    started = time.perf_counter()
    with _backend(backend, parallel_backend):
        # loky hands each result over as soon as it is done; Ray's joblib backend returns them all at the end.
        runner = Parallel(n_jobs=jobs, return_as="generator_unordered" if backend == "loky" else "list")
        results = list(
            _progress(runner(delayed(run_job)(config, n, s, tb_dir) for n, s in tasks), len(tasks), progress)
        )
    results.sort(key=lambda r: (names.index(r.strategy), r.seed))
    elapsed = time.perf_counter() - started
    write_curves_csv(results, out / "curves.csv", config["n_rollouts"])
    plot_curves(results, out / "curves.png", config)
    (out / "summary.md").write_text(summary_markdown(results, config, elapsed, jobs), encoding="utf-8")
    return results


def _backend(name: str, parallel_backend: Any) -> Any:
    if name == "loky":
        return parallel_backend("loky")
    if name == "ray":
        from ray.util.joblib import register_ray

        register_ray()
        return parallel_backend("ray")
    raise ValueError(f"backend must be 'loky' or 'ray', got {name!r}")


def _progress(results: Iterable[RunResult], total: int, enabled: bool) -> Iterable[RunResult]:
    if not enabled:
        return results
    from tqdm.auto import tqdm

    return tqdm(results, total=total, desc="runs", unit="run")


# ---------------------------------------------------------------------------------------------- outputs
def write_curves_csv(results: Iterable[RunResult], path: Path, n_rollouts: int) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for result in results:
            for update, (rollouts, reward) in enumerate(result.curve):
                writer.writerow([result.strategy, result.seed, update, rollouts, f"{reward:.10g}"])


def _grouped(results: Iterable[RunResult]) -> dict[str, list[RunResult]]:
    groups: dict[str, list[RunResult]] = {}
    for result in results:
        groups.setdefault(result.strategy, []).append(result)
    return groups


def plot_curves(results: Iterable[RunResult], path: Path, config: Mapping[str, Any]) -> None:
    """Mean ± 2 std of the reward of the policy mean per strategy, against rollouts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4.5))
    for name, runs in _grouped(results).items():
        length = min(len(r.curve) for r in runs)
        if length == 0:
            continue
        rewards = np.array([[value for _, value in r.curve[:length]] for r in runs])
        rollouts = np.array([rollout for rollout, _ in runs[0].curve[:length]])
        mean, spread = rewards.mean(axis=0), 2.0 * rewards.std(axis=0)
        (line,) = axis.plot(rollouts, mean, label=f"{name} ({len(runs)} seeds)")
        axis.fill_between(rollouts, mean - spread, mean + spread, color=line.get_color(), alpha=0.15)
    if config.get("threshold") is not None:
        axis.axhline(config["threshold"], color="k", linestyle=":", label="threshold")
    axis.set(xlabel="rollouts", ylabel="reward of the policy mean", title=f"{config['name']}: mean ± 2 std")
    axis.legend(fontsize="small")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def summary_markdown(
    results: Iterable[RunResult], config: Mapping[str, Any], elapsed: float, jobs: int
) -> str:
    threshold = config.get("threshold")
    lines = [
        f"# {config['name']}: comparison",
        "",
        f"{config['n_rollouts']} rollouts per update, {config['updates']} updates, "
        f"env `{config['env']['id']}` {config['env']['kwargs'] or ''}; "
        + (
            f"success = final reward of the policy mean ≥ {threshold}."
            if threshold is not None
            else "no success threshold: compare the final rewards and the curves."
        ),
        f"Total wall time {elapsed:.1f} s with {jobs} parallel jobs.",
        "",
        "| strategy | runs | success | final reward (mean ± std) | median rollouts to threshold "
        "| wall time per run (s) |",
        "|---|---|---|---|---|---|",
    ]
    for name, runs in _grouped(results).items():
        finals = np.array([r.final_reward for r in runs])
        success = f"{int(np.sum(finals >= threshold))}/{len(runs)}" if threshold is not None else "–"
        median_rollouts = float(np.median([r.rollouts_to(threshold) for r in runs]))
        shown = "–" if threshold is None else "∞" if math.isinf(median_rollouts) else f"{median_rollouts:g}"
        walls = np.array([r.wall_seconds for r in runs])
        lines.append(
            f"| {name} | {len(runs)} | {success} | {finals.mean():.4g} ± {finals.std():.2g} "
            f"| {shown} | {walls.mean():.2f} |"
        )
    failures = _failure_lines(results, threshold)
    return "\n".join([*lines, *failures, ""])


def _failure_lines(results: Iterable[RunResult], threshold: float | None) -> list[str]:
    """Mean final reward of the unsuccessful runs (the paper quotes it for the bottle task)."""
    if threshold is None:
        return []
    lines = ["", "| strategy | failures | mean final reward of failures |", "|---|---|---|"]
    for name, runs in _grouped(results).items():
        failed = [r.final_reward for r in runs if not r.final_reward >= threshold]
        mean = f"{np.mean(failed):.3f}" if failed else "–"
        lines.append(f"| {name} | {len(failed)} | {mean} |")
    return lines
