"""The Gymnasium results table (rl-baselines3-zoo's benchmark.md shape): every env of the per-env table.

For one env of ``configs/hyperparams/gym.yml`` this trains DREPS, REPS, pycma, random search (through the
trainer, with the table's defaults: what ``train --env`` gives) and sb3-contrib's ARS (on the underlying
env, the table's ``ars`` section) with the same seeds and the same budget in episodes; the return of
each policy mean (ARS: its deterministic policy) is scored after every block of episodes on the wrapper's
episode seeds. Rows go to ``OUT/<env>/curves.csv`` as each run finishes, so a piece can be stopped and
the same command resumes it. ``report`` then writes ``docs/results/gym/benchmark.md``: per env and method
the runs reaching the threshold, the episodes to it (median and IQR over seeds), the final return after
the budget (median and IQR) and its IQM with a 95 % stratified-bootstrap interval from ``rliable``.

``evotorch`` runs EvoTorch's ``GymNE`` (PGPE and CMA-ES, ``Linear(obs_length, act_length)``: the same
a·(o + 1) linear policy, with its own observation normalisation) on the same budget and seeds, scored
the same way: an outside reference, needing the ``gymbench`` extra.

    python benchmarks/bench_zoo.py run Swimmer-v5 --seeds 5 --jobs 2          # resumable
    python benchmarks/bench_zoo.py evotorch Swimmer-v5 --seeds 5 --jobs 2
    python benchmarks/bench_zoo.py report                                    # benchmark.md from every csv

Heavy: run each piece as ``nice -n 10 flock /work/locks/heavy.lock python benchmarks/bench_zoo.py ...``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from bench_gym import Row, append_rows, read_rows, run_ars, run_trainer, runs_of  # noqa: E402

METHODS = ("dreps", "reps", "cmaes", "ars", "random")
EVOTORCH = ("evotorch-pgpe", "evotorch-cmaes")
NAMES = {
    "dreps": "DREPS", "reps": "REPS", "cmaes": "pycma", "ars": "ARS (sb3-contrib)", "random": "random search",
    "evotorch-pgpe": "EvoTorch PGPE", "evotorch-cmaes": "EvoTorch CMA-ES",
}  # fmt: skip
OUT = ROOT / "docs" / "results" / "gym" / "zoo"
REPORT = ROOT / "docs" / "results" / "gym" / "benchmark.md"


# ---------------------------------------------------------------------------------------------- runs
def env_config(env_id: str, method: str, episodes: int | None) -> dict[str, Any]:
    """The config ``train --env`` builds for this method (ARS: the table's ``ars`` section)."""
    from trainers.experiments.zoo import zoo_config

    strategy = method if method in ("dreps", "reps", "cmaes", "random", "ars") else "random"
    config, _ = zoo_config(env_id, strategy, episodes)
    if method not in config["strategies"]:
        config["strategies"] = {method: {}}
    return config


def run_one(env_id: str, method: str, seed: int, episodes: int | None) -> list[Row]:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    config = env_config(env_id, method, episodes)
    if method == "ars":
        return run_ars(config, method, seed)
    if method.startswith("evotorch-"):
        return run_evotorch(config, method, seed)
    return run_trainer(config, method, seed)


def run_evotorch(config: dict[str, Any], method: str, seed: int) -> list[Row]:
    """EvoTorch's GymNE on the same linear policy and budget; its center scored on our episode seeds."""
    import gymnasium as gym
    import torch
    from bench_gym import _row
    from evotorch.algorithms import CMAES, PGPE
    from evotorch.neuroevolution import GymNE

    torch.manual_seed(seed)
    np.random.seed(seed)
    kwargs = dict(config["env"]["kwargs"])
    env_id = kwargs.pop("env_id")
    problem = GymNE(
        env=env_id, network="Linear(obs_length, act_length)", observation_normalization=True, num_episodes=1
    )
    n, std = config["n_rollouts"] + config["n_rollouts"] % 2, float(config["init_std"])
    if method == "evotorch-pgpe":  # EvoTorch's documented MuJoCo settings (ClipUp, symmetric sampling)
        searcher = PGPE(
            problem, popsize=n, center_learning_rate=0.01125, stdev_learning_rate=0.1, stdev_init=std,
            optimizer="clipup", optimizer_config={"max_speed": 0.0225},
        )  # fmt: skip
    else:
        searcher = CMAES(problem, stdev_init=std, popsize=n)
    scorer = gym.make("dreps_gym/Episodic-v0", env_id=env_id, **kwargs).unwrapped
    scorer.reset(seed=seed)
    low, high = scorer.inner.action_space.low, scorer.inner.action_space.high
    budget, started, rows, best = config["n_rollouts"] * config["updates"], time.perf_counter(), [], -math.inf

    def score() -> float:
        policy = problem.to_policy(searcher.status.get("center", None))

        def act(obs: np.ndarray, t: int) -> np.ndarray:
            with torch.no_grad():
                out = policy(torch.as_tensor(obs, dtype=torch.float32)).numpy()
            return np.clip(out.astype(np.float64), low, high)

        return scorer.evaluate_controller(act)[0]

    episodes = steps = 0
    rows.append(_row(method, seed, 0, 0, 0, score(), best, started))
    try:
        while episodes < budget:
            searcher.step()
            episodes = int(problem.status.get("total_episode_count", episodes + n))
            steps = int(problem.status.get("total_interaction_count", steps))
            best = max(best, float(searcher.population.evals.max()))
            rows.append(_row(method, seed, len(rows), episodes, steps, score(), best, started))
    finally:
        scorer.close()
    return rows


def sweep(env_id: str, methods: list[str], seeds: int, jobs: int, episodes: int | None, out: Path) -> None:
    """Run the (method, seed) pairs missing from ``out/curves.csv``, two at a time."""
    from joblib import Parallel, delayed

    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "run.json"
    budget = env_config(env_id, "dreps", episodes)
    meta = {
        "env": env_id,
        "episodes": budget["n_rollouts"] * budget["updates"],
        "threshold": budget["threshold"],
    }
    if meta_path.is_file() and json.loads(meta_path.read_text()) != meta:
        raise SystemExit(f"{out} holds runs with {json.loads(meta_path.read_text())}, not {meta}")
    meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    csv_path = out / "curves.csv"
    done = {(r["strategy"], r["seed"]) for r in read_rows(csv_path)}
    tasks = [(m, s) for s in range(seeds) for m in methods if (m, s) not in done]
    started = time.perf_counter()
    runner = Parallel(n_jobs=jobs, return_as="generator_unordered")
    for rows in runner(delayed(run_one)(env_id, m, s, episodes) for m, s in tasks):
        append_rows(csv_path, rows)
        print(
            f"{env_id} {rows[0]['strategy']} seed {rows[0]['seed']}: final {rows[-1]['reward']:.1f}",
            flush=True,
        )
    print(f"{len(tasks)} runs in {time.perf_counter() - started:.0f} s; load average {os.getloadavg()}")


# ---------------------------------------------------------------------------------------------- report
def episodes_to(run: list[Row], threshold: float | None) -> float:
    """Episodes until the policy mean's return first reaches ``threshold`` (inf if never)."""
    if threshold is None:
        return math.nan
    return next((float(r["episodes"]) for r in run if r["reward"] >= threshold), math.inf)


def quartiles(values: list[float]) -> tuple[float, float, float]:
    """(25 %, median, 75 %); a quartile that falls among runs that never reached is ∞.

    The runs that never reached are ranked last by a finite stand-in (∞ in numpy's interpolation would
    turn a quartile that sits exactly on a finite run into NaN), and a quartile past the largest finite
    value is one of theirs."""
    array = np.asarray(values, dtype=np.float64)
    finite = array[np.isfinite(array)]
    if finite.size == 0:
        return math.inf, math.inf, math.inf
    largest = float(finite.max())
    stand_in = np.where(np.isfinite(array), array, 2.0 * abs(largest) + 1.0)
    q = np.percentile(stand_in, [25, 50, 75])
    return tuple(math.inf if v > largest else float(v) for v in q)  # type: ignore[return-value]


def iqm_interval(values: list[float], reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """rliable's interquartile mean of the runs and its 95 % percentile-bootstrap interval."""
    from rliable import library, metrics

    scores = {"m": np.asarray(values, dtype=np.float64).reshape(-1, 1)}
    point, interval = library.get_interval_estimates(
        scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps,
        random_state=np.random.RandomState(seed),
    )  # fmt: skip
    return float(point["m"][0]), float(interval["m"][0, 0]), float(interval["m"][1, 0])


def _fmt(value: float) -> str:
    if math.isnan(value):
        return "–"
    return "∞" if math.isinf(value) else f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def env_table(folder: Path) -> list[str]:
    meta = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    rows = read_rows(folder / "curves.csv")
    threshold = meta["threshold"]
    lines = []
    runs = runs_of(rows)
    order = [m for m in (*METHODS, *EVOTORCH) if m in runs]
    for method in order:
        seeds = runs[method]
        hits = [episodes_to(run, threshold) for run in seeds.values()]
        finals = [run[-1]["reward"] for run in seeds.values()]
        reached = "–" if threshold is None else f"{sum(math.isfinite(h) for h in hits)}/{len(hits)}"
        if threshold is None:
            to_target = "–"
        else:
            lo, med, hi = quartiles(hits)
            to_target = f"{_fmt(med)} [{_fmt(lo)}, {_fmt(hi)}]"
        lo, med, hi = quartiles(finals)
        iqm, ci_lo, ci_hi = iqm_interval(finals)
        wall = np.median([run[-1]["wall_time"] for run in seeds.values()])
        lines.append(
            f"| {meta['env']} | {NAMES.get(method, method)} | {len(seeds)} | {meta['episodes']:,} | "
            f"{_fmt(threshold) if threshold is not None else '–'} | {reached} | {to_target} | "
            f"{med:.1f} [{lo:.1f}, {hi:.1f}] | {iqm:.1f} [{ci_lo:.1f}, {ci_hi:.1f}] | {wall:.0f} |"
        )
    return lines


def report(out: Path, path: Path) -> str:
    folders = sorted(p.parent for p in out.glob("*/curves.csv"))
    header = [
        "| env | method | seeds | budget (episodes) | threshold | runs reaching | episodes to threshold, "
        "median [IQR] | final return, median [IQR] | final return, IQM [95 % CI] | wall s / run |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines = [line for folder in folders for line in env_table(folder)]
    from trainers.experiments.zoo import load_table

    measured = {folder.name for folder in folders}
    missing = [env for env in load_table() if env not in measured]
    note = [f"\nNot measured yet: {', '.join(missing)}."] if missing else []
    text = "\n".join([*header, *lines, *note, ""])
    path.write_text(text, encoding="utf-8")
    return text


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("what", choices=("run", "evotorch", "report"))
    parser.add_argument("env", nargs="?", help="a Gymnasium id of the table")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--methods", nargs="+", help=f"default: {' '.join(METHODS)} (evotorch: both)")
    parser.add_argument("--episodes", type=int, help="budget (default: the table's episodes)")
    parser.add_argument("--out", type=Path, default=OUT, help=f"folder of the env folders (default {OUT})")
    args = parser.parse_args()
    if args.what == "report":
        print(report(args.out, REPORT if args.out == OUT else args.out / "benchmark.md"))
        return
    if not args.env:
        parser.error("give an env id")
    methods = args.methods or list(EVOTORCH if args.what == "evotorch" else METHODS)
    sweep(args.env, methods, args.seeds, args.jobs, args.episodes, args.out / args.env)


if __name__ == "__main__":
    main()
