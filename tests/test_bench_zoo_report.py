"""The Gymnasium results table's statistics (``benchmarks/bench_zoo.py``): quartiles of "episodes to the
threshold" where some runs never reach it."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_zoo.py"


@pytest.fixture(scope="module")
def bench_zoo() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_zoo", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_median_on_a_run_that_reached_is_that_run(bench_zoo: ModuleType) -> None:
    assert bench_zoo.quartiles([1960.0, 2000.0, math.inf]) == (1980.0, 2000.0, math.inf)


def test_quartiles_among_runs_that_never_reached_are_infinite(bench_zoo: ModuleType) -> None:
    assert bench_zoo.quartiles([100.0, math.inf, math.inf]) == (math.inf, math.inf, math.inf)
    assert bench_zoo.quartiles([math.inf] * 3) == (math.inf, math.inf, math.inf)
    assert bench_zoo.quartiles([5.0, 6.0, 7.0]) == (5.5, 6.0, 6.5)


def test_runs_reaching_count_scores_not_single_lucky_episodes(bench_zoo: ModuleType, tmp_path: Path) -> None:
    """A one-episode reward over the threshold is a lucky start; only an evaluation mean counts."""
    import json

    pytest.importorskip("rliable")
    from trainers.experiments.jobs import CSV_COLUMNS

    folder = tmp_path / "Reacher-v5"
    folder.mkdir()
    rows = [  # update, rollouts, one-episode reward, eval mean, eval episodes
        ("dreps", 0, 0, 0, -2.9, -12.0, 10), ("dreps", 0, 1, 16, -3.0, "", ""),
        ("dreps", 0, 2, 32, -9.0, -3.5, 100),
        ("ars", 0, 0, 0, -2.9, -12.0, 10), ("ars", 0, 1, 16, -2.0, "", ""),
        ("ars", 0, 2, 32, -1.0, -5.0, 100),
    ]  # fmt: skip
    lines = [",".join(CSV_COLUMNS)] + [
        f"{s},{seed},{u},{r},{rew},0,1.0,{m},{'' if m == '' else 1.0},{n},"  # no best sample
        for s, seed, u, r, rew, m, n in rows
    ]
    (folder / "curves.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    meta = {
        "env": {"id": "dreps_gym/Episodic-v0", "kwargs": {"env_id": "Reacher-v5"}},
        "n_rollouts": 16, "updates": 2, "threshold": -3.75,
        "evaluation": {"n_episodes": 10, "every": 32, "final_episodes": 100},
    }  # fmt: skip
    (folder / "run.json").write_text(json.dumps(meta), encoding="utf-8")
    dreps, ars = bench_zoo.env_table(folder)
    assert "| DREPS | 1 | 32 | 32 | -3.75 | 1/1 | 32 [32, 32] | -3.5 [-3.5, -3.5] |" in dreps
    assert "| ARS (sb3-contrib) | 1 | 32 | 32 | -3.75 | 0/1 | ∞ [∞, ∞] | -5.0 [-5.0, -5.0] |" in ars


def test_the_iqm_interval_is_the_same_for_the_same_runs(bench_zoo: ModuleType) -> None:
    """rliable's bootstrap drew from numpy's global generator: two reports of one folder differed."""
    pytest.importorskip("rliable")
    values = [1.0, 5.0, 3.0, 8.0, 2.0]
    assert bench_zoo.iqm_interval(values) == bench_zoo.iqm_interval(values)
