"""The Gymnasium results table (rl-baselines3-zoo's benchmark.md shape): every env of the per-env table.

For one env of ``configs/hyperparams/gym.yml`` this builds the comparison config ``train --env`` would
train each method with (DREPS, REPS, pycma, random search through the trainer, sb3-contrib's ARS on the
underlying env; the same seeds, budget in episodes, N and ``init_std``; ARS' own step sizes from its
section) and runs it through the comparison runner (``compare``: parallel jobs, a run's rows appended
as it finishes, ``--resume`` by default), into ``OUT/<env>/``. Every method's policy mean is scored as
:mod:`envs.evaluation` says: 10 evaluation episodes on fixed seeds training never draws, every E training
episodes (the row's ``evaluation.every``, by default about 20 scores a run), and 100 episodes for the last
policy. ``report`` then writes ``docs/results/gym/benchmark.md``: per env and method the runs reaching
the threshold (the first score ≥ the threshold), the training episodes to it (median and IQR over
seeds), the final score (median and IQR) and its IQM with a 95 % stratified-bootstrap interval from
``rliable``.

``evotorch`` runs EvoTorch's ``GymNE`` (PGPE and CMA-ES, ``Linear(obs_length, act_length)``: the same
a·(o + 1) linear policy, with its own observation normalisation) on the same budget and seeds, scored by
the same evaluation function: an outside reference, needing the ``gymbench`` extra. Its rows go to
``OUT/<env>/evotorch.csv`` (the same columns).

    python benchmarks/bench_zoo.py run Swimmer-v5 --seeds 5 --jobs 2          # resumable
    python benchmarks/bench_zoo.py evotorch Swimmer-v5 --seeds 3
    python benchmarks/bench_zoo.py report                                    # benchmark.md from every env
"""

from __future__ import annotations

import argparse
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

import numpy as np  # noqa: E402

METHODS = ("dreps", "reps", "cmaes", "ars", "random")
EVOTORCH = ("evotorch-pgpe", "evotorch-cmaes")
NAMES = {
    "dreps": "DREPS", "reps": "REPS", "cmaes": "pycma", "ars": "ARS (sb3-contrib)", "random": "random search",
    "evotorch-pgpe": "EvoTorch PGPE", "evotorch-cmaes": "EvoTorch CMA-ES",
}  # fmt: skip
OUT = ROOT / "docs" / "results" / "gym" / "zoo"
REPORT = ROOT / "docs" / "results" / "gym" / "benchmark.md"


# ---------------------------------------------------------------------------------------------- runs
def table_config(env_id: str, methods: list[str], episodes: int | None) -> dict[str, Any]:
    """One comparison config holding every method's ``train --env`` config (they share all but their
    own section: a row that gave a method another N or ``init_std`` would not be a fair table)."""
    from trainers.experiments.zoo import zoo_config

    configs = [zoo_config(env_id, method, episodes)[0] for method in methods]
    shared = ("env", "n_rollouts", "updates", "init_std", "threshold", "evaluation")
    for method, config in zip(methods, configs, strict=True):
        for key in shared:
            if config[key] != configs[0][key]:
                raise SystemExit(f"{env_id}: {method}'s {key} differs from {methods[0]}'s in the table")
    merged = dict(configs[0])
    merged["strategies"] = {m: dict(c["strategies"][m]) for m, c in zip(methods, configs, strict=True)}
    merged["seeds"] = 1
    return merged


def sweep(env_id: str, methods: list[str], seeds: int, jobs: int, episodes: int | None, out: Path) -> None:
    """The missing (method, seed) runs of ``out`` through the comparison runner, resumed."""
    from trainers.experiments.compare import compare

    config = table_config(env_id, methods, episodes)
    started = time.perf_counter()
    resume = (out / "curves.csv").is_file() or (out / "run.json").is_file()
    compare(config, out, seeds=seeds, jobs=jobs, progress=False, strategies=methods, resume=resume)
    print(f"{env_id}: {time.perf_counter() - started:.0f} s; load average {os.getloadavg()}", flush=True)


def run_evotorch(config: dict[str, Any], method: str, seed: int) -> Any:
    """EvoTorch's GymNE on the same linear policy and budget; its centre scored by the evaluation function."""
    import gymnasium as gym
    import torch
    from evotorch.algorithms import CMAES, PGPE
    from evotorch.neuroevolution import GymNE

    from envs.evaluation import evaluate_controller
    from trainers.experiments.jobs import RunResult

    torch.set_num_threads(1)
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
    low, high = scorer.inner.action_space.low, scorer.inner.action_space.high
    plan, budget = config["evaluation"], config["n_rollouts"] * config["updates"]
    result = RunResult(method, seed, [], 0.0)
    started = time.perf_counter()

    def point(episodes: int, steps: int, n_episodes: int) -> None:
        policy = problem.to_policy(searcher.status.get("center", None))

        def act(obs: np.ndarray, t: int) -> np.ndarray:
            with torch.no_grad():
                out = policy(torch.as_tensor(obs, dtype=torch.float32)).numpy()
            return np.clip(out.astype(np.float64), low, high)

        score = evaluate_controller(scorer, act, n_episodes, seed)
        result.curve.append((episodes, score.mean))
        result.env_steps.append(steps)
        result.wall_times.append(time.perf_counter() - started)
        result.evaluations[episodes] = (score.mean, score.std, score.n_episodes)

    episodes = steps = 0
    point(0, 0, plan["n_episodes"])
    try:
        while episodes < budget:
            searcher.step()
            episodes = int(problem.status.get("total_episode_count", episodes + n))
            steps = int(problem.status.get("total_interaction_count", steps))
            if episodes >= budget:
                point(episodes, steps, plan["final_episodes"] or plan["n_episodes"])
            elif episodes - result.curve[-1][0] >= plan["every"]:
                point(episodes, steps, plan["n_episodes"])
    finally:
        scorer.close()
    result.wall_seconds = time.perf_counter() - started
    return result


def sweep_evotorch(env_id: str, methods: list[str], seeds: int, episodes: int | None, out: Path) -> None:
    """EvoTorch's runs missing from ``out/evotorch.csv``, one at a time (each row block appended)."""
    from trainers.experiments.jobs import append_curve
    from trainers.experiments.plotting import read_curves

    config = table_config(env_id, ["dreps"], episodes)
    path = out / "evotorch.csv"
    out.mkdir(parents=True, exist_ok=True)
    done = {(c.strategy, c.seed) for c in read_curves(path)} if path.is_file() else set()
    for seed in range(seeds):
        for method in methods:
            if (method, seed) not in done:
                result = run_evotorch(config, method, seed)
                append_curve(path, result)
                print(f"{env_id} {method} seed {seed}: final {result.curve[-1][1]:.1f}", flush=True)


# ---------------------------------------------------------------------------------------------- report
def episodes_to(curve: Any, threshold: float | None) -> float:
    """Training episodes until the first score ≥ ``threshold`` (inf if never, NaN without threshold)."""
    if threshold is None:
        return math.nan
    return next(
        (float(e) for e, s in zip(curve.columns["rollouts"], curve.reward, strict=True) if s >= threshold),
        math.inf,
    )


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
    """rliable's interquartile mean of the runs and its 95 % percentile-bootstrap interval.

    The bootstrap (arch's, under rliable) ignores the ``random_state`` it is handed and draws from
    numpy's global generator, so that one is seeded for the call (and put back): the same runs give the
    same interval."""
    from rliable import library, metrics

    scores = {"m": np.asarray(values, dtype=np.float64).reshape(-1, 1)}
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        point, interval = library.get_interval_estimates(
            scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps,
            random_state=np.random.RandomState(seed),
        )  # fmt: skip
    finally:
        np.random.set_state(saved)
    return float(point["m"][0]), float(interval["m"][0, 0]), float(interval["m"][1, 0])


def _fmt(value: float) -> str:
    if math.isnan(value):
        return "–"
    return "∞" if math.isinf(value) else f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def env_curves(folder: Path) -> dict[str, list[Any]]:
    """The scored runs of an env folder (the comparison's and EvoTorch's), by method."""
    from trainers.experiments.plotting import read_curves

    runs: dict[str, list[Any]] = {}
    for name in ("curves.csv", "evotorch.csv"):
        if (folder / name).is_file():
            for curve in read_curves(folder / name):
                runs.setdefault(curve.strategy, []).append(curve.scored())
    return runs


def env_table(folder: Path) -> list[str]:
    from trainers.experiments.folders import read_run_json

    meta = read_run_json(folder / "run.json")
    threshold, budget = meta["threshold"], meta["n_rollouts"] * meta["updates"]
    runs = env_curves(folder)
    lines = []
    for method in [m for m in (*METHODS, *EVOTORCH) if m in runs]:
        curves = sorted(runs[method], key=lambda c: c.seed)
        hits = [episodes_to(c, threshold) for c in curves]
        finals = [float(c.reward[-1]) for c in curves]
        reached = "–" if threshold is None else f"{sum(math.isfinite(h) for h in hits)}/{len(hits)}"
        to_target = "–"
        if threshold is not None:
            lo, med, hi = quartiles(hits)
            to_target = f"{_fmt(med)} [{_fmt(lo)}, {_fmt(hi)}]"
        lo, med, hi = quartiles(finals)
        iqm, ci_lo, ci_hi = iqm_interval(finals)
        wall = np.median([c.columns["wall_time"][-1] for c in curves])
        lines.append(
            f"| {meta['env']['kwargs']['env_id']} | {NAMES.get(method, method)} | {len(curves)} | "
            f"{budget:,} | "
            f"{meta['evaluation']['every']:,} | {_fmt(threshold) if threshold is not None else '–'} | "
            f"{reached} | {to_target} | {med:.1f} [{lo:.1f}, {hi:.1f}] | "
            f"{iqm:.1f} [{ci_lo:.1f}, {ci_hi:.1f}] | {wall:.0f} |"
        )
    return lines


def report(out: Path, path: Path) -> str:
    from trainers.experiments.zoo import load_table

    folders = sorted(p.parent for p in out.glob("*/run.json"))
    header = [
        "Every score is the mean return of the policy mean over evaluation episodes on fixed seeds that "
        "training never draws (the observation normaliser frozen, the unshaped env return): 10 episodes "
        "every E training episodes (the column), 100 for the last policy. Runs reaching: the first score "
        "≥ the threshold; final: the last policy's 100-episode score. Evaluation episodes are not charged "
        "to the budget.",
        "",
        "| env | method | seeds | budget (episodes) | E | threshold | runs reaching | episodes to threshold, "
        "median [IQR] | final score, median [IQR] | final score, IQM [95 % CI] | wall s / run |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines = [line for folder in folders for line in env_table(folder)]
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
    if args.what == "evotorch":
        sweep_evotorch(
            args.env, list(args.methods or EVOTORCH), args.seeds, args.episodes, args.out / args.env
        )
        return
    sweep(args.env, list(args.methods or METHODS), args.seeds, args.jobs, args.episodes, args.out / args.env)


if __name__ == "__main__":
    main()
