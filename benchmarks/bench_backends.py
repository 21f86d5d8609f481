"""How far the bottle task's kinematic backend can be trusted: agreement with PyBullet physics.

Every bottle result is learned on the kinematic backend (a bottle is down when the tool's disc touches
its disc). This benchmark runs the same parameter vectors on both backends and reports the share that
agree on the number of bottles down, on *crossed*, and on the reward within 0.05, for

* ``random``: 1,000 θ from N(0, I), the initial policy's samples;
* ``dreps`` / ``reps``: the final policy means of ``--seeds`` runs of ``configs/bottles.yaml``
  (100 updates of 50 rollouts, learned on the kinematic backend, as in the paper's experiment).

Each finished item is appended to ``OUT/rows.csv`` at once (so an interrupted run keeps its results and
``--resume`` goes on from them); the summary is printed and written to ``OUT/summary.md``.

    python benchmarks/bench_backends.py --out docs/results/backends          # full (README's table)
    python benchmarks/bench_backends.py --n-random 50 --seeds 2 --out /tmp/b  # quick check
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.wam.bottles import WamBottlesEnv
from trainers.experiments.config import load_config
from trainers.strategies import make_strategy

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "bottles.yaml"
REWARD_TOLERANCE = 0.05
FIELDS = (
    "set",
    "index",
    "reward_kinematic",
    "reward_pybullet",
    "down_kinematic",
    "down_pybullet",
    "crossed_kinematic",
    "crossed_pybullet",
    "seconds",
)


def final_mean(config: Mapping[str, Any], strategy: str, seed: int, env: WamBottlesEnv) -> np.ndarray:
    """The policy mean after the config's budget, learned on the kinematic ``env`` (ask/tell loop)."""
    dim = env.param_dim
    std = float(config["init_std"])
    search = make_strategy(
        strategy, np.zeros(dim), std**2 * np.eye(dim), seed=seed, **config["strategies"][strategy]
    )
    for _ in range(int(config["updates"])):
        thetas = search.ask(int(config["n_rollouts"]))
        rewards, _ = env.evaluate_batch(thetas)
        search.tell(thetas, rewards)
    return np.asarray(search.mean, dtype=np.float64)


def compare_backends(
    theta: np.ndarray, kinematic: WamBottlesEnv, physics: WamBottlesEnv
) -> dict[str, float | int | bool]:
    """One θ on both backends: rewards, bottles down and crossed of each."""
    row: dict[str, float | int | bool] = {}
    for name, env in (("kinematic", kinematic), ("pybullet", physics)):
        rewards, info = env.evaluate_batch(theta[None, :])
        row[f"reward_{name}"] = float(rewards[0])
        row[f"down_{name}"] = int(info["bottles_down"][0])
        row[f"crossed_{name}"] = bool(info["crossed"][0])
    return row


def items(
    config: Mapping[str, Any], n_random: int, seeds: int, strategies: list[str]
) -> Iterator[tuple[str, int]]:
    """Every (set, index) of the benchmark, the cheap random set first."""
    yield from (("random", k) for k in range(n_random))
    for strategy in strategies:
        yield from ((strategy, seed) for seed in range(seeds))


def read_done(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def append_row(path: Path, row: Mapping[str, Any]) -> None:
    """Append one finished item (header first if the file is new), flushed at once."""
    new = not path.exists()
    with path.open("a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)
        handle.flush()


def summarise(rows: list[dict[str, str]]) -> str:
    """A Markdown table: per set, the share of agreement on bottles down, crossed and reward."""
    header = (
        "set",
        "n",
        "bottles down agree",
        "crossed agree",
        "reward within 0.05",
        "success kin.",
        "success phys.",
    )
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    for name in dict.fromkeys(r["set"] for r in rows):
        group = [r for r in rows if r["set"] == name]
        down = np.mean([r["down_kinematic"] == r["down_pybullet"] for r in group])
        crossed = np.mean([r["crossed_kinematic"] == r["crossed_pybullet"] for r in group])
        close = np.mean(
            [
                abs(float(r["reward_kinematic"]) - float(r["reward_pybullet"])) <= REWARD_TOLERANCE
                for r in group
            ]
        )
        success = [
            np.mean([float(r[f"reward_{b}"]) > -1.0 for r in group]) for b in ("kinematic", "pybullet")
        ]
        cells = (
            name,
            len(group),
            f"{down:.1%}",
            f"{crossed:.1%}",
            f"{close:.1%}",
            *(f"{s:.0%}" for s in success),
        )
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    lines.append("")
    lines.append(disagreements(rows))
    return "\n".join(lines)


def disagreements(rows: list[dict[str, str]]) -> str:
    """How the backends disagree: kinematic counts more bottles down than physics, or fewer."""
    more = sum(int(r["down_kinematic"]) > int(r["down_pybullet"]) for r in rows)
    fewer = sum(int(r["down_kinematic"]) < int(r["down_pybullet"]) for r in rows)
    return (
        f"Disagreements over all {len(rows)} θ: kinematic counts more bottles down than physics in {more}"
        f" (a touch that does not topple), fewer in {fewer} (physics knocks a bottle the disc test misses)."
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", default="runs/bench_backends", help="folder for rows.csv and summary.md")
    parser.add_argument("--n-random", type=int, default=1000, help="θ from N(0, I)")
    parser.add_argument("--seeds", type=int, default=50, help="learning runs per strategy")
    parser.add_argument("--strategies", nargs="+", default=["dreps", "reps"])
    parser.add_argument("--resume", action="store_true", help="skip the items already in OUT/rows.csv")
    args = parser.parse_args(argv)
    config = load_config(CONFIG)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows_path = out / "rows.csv"
    if not args.resume and rows_path.exists():
        rows_path.unlink()
    done = {(r["set"], int(r["index"])) for r in read_done(rows_path)}
    layout = config["env"]["kwargs"].get("layout")
    kinematic = WamBottlesEnv(backend="kinematic", reward="paper14", layout=layout)
    physics = WamBottlesEnv(backend="pybullet", reward="paper14", layout=layout)
    random_thetas = np.random.default_rng(0).normal(size=(args.n_random, kinematic.param_dim))
    started = time.perf_counter()
    try:
        for name, index in items(config, args.n_random, args.seeds, args.strategies):
            if (name, index) in done:
                continue
            t0 = time.perf_counter()
            theta = random_thetas[index] if name == "random" else final_mean(config, name, index, kinematic)
            row = compare_backends(theta, kinematic, physics)
            append_row(rows_path, {"set": name, "index": index, **row, "seconds": time.perf_counter() - t0})
    finally:
        physics.close()
        kinematic.close()
    rows = read_done(rows_path)
    summary = summarise(rows) + f"\n\nWall time of this invocation: {time.perf_counter() - started:.0f} s.\n"
    (out / "summary.md").write_text(summary)
    print(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
