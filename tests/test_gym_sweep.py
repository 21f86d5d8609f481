"""The Gymnasium sweeps run through the comparison runner, in the columns of their committed results.

``docs/results/gym/{mountaincar,swimmer}/`` were measured by an earlier sweep script whose curves.csv
named the rollouts ``episodes`` and carried a ``best_sample`` column; ``compare`` now writes every one of
those measurements (``best_sample`` included), ``plotting.read_curves`` reads both layouts, and
``--resume`` upgrades a compare folder written before ``best_sample`` existed.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from trainers.experiments.compare import compare
from trainers.experiments.config import load_config, validate_config
from trainers.experiments.jobs import CSV_COLUMNS, PREVIOUS_COLUMNS
from trainers.experiments.plotting import read_curves

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "results" / "gym"


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def committed_columns(study: str) -> list[str]:
    with (COMMITTED / study / "curves.csv").open(newline="", encoding="utf-8") as handle:
        return next(csv.reader(handle))


@pytest.mark.parametrize("study", ["mountaincar", "swimmer"])
def test_compare_writes_every_column_of_the_committed_sweeps(study: str) -> None:
    """Each column of the committed curves.csv is one compare writes (``episodes`` under its name
    ``rollouts``), and the one reader reads the committed file: no second format is needed."""
    renamed = ["rollouts" if name == "episodes" else name for name in committed_columns(study)]
    assert set(renamed) <= set(CSV_COLUMNS)
    curves = read_curves(COMMITTED / study / "curves.csv")
    assert {"reps", "dreps", "cmaes", "ars"} <= {curve.strategy for curve in curves}
    for curve in curves:
        assert curve.columns["rollouts"][0] == 0 and np.all(np.diff(curve.columns["rollouts"]) > 0)
        assert {"env_steps", "wall_time", "best_sample"} <= set(curve.columns)


def test_the_mountaincar_sweep_runs_end_to_end_through_compare(tmp_path: Path) -> None:
    """``compare configs/mountaincar.yaml`` on a tiny budget (1 seed, 2 updates, 1-episode scores): the
    committed sweep's measurements, in compare's columns, and the best sample's episodes to 90."""
    config = load_config(ROOT / "configs" / "mountaincar.yaml")
    config["updates"] = 2
    config["evaluation"] = {"n_episodes": 1, "every": 10, "final_episodes": 1}
    (result,) = compare(config, tmp_path, seeds=1, jobs=1, progress=False, strategies=["dreps"])
    rows = read_rows(tmp_path / "curves.csv")
    assert tuple(rows[0]) == CSV_COLUMNS and [row["rollouts"] for row in rows] == ["0", "10", "20"]
    best = [float(row["best_sample"]) for row in rows]
    assert best[0] == -math.inf and all(math.isfinite(b) for b in best[1:]) and best == sorted(best)
    assert [int(row["env_steps"]) for row in rows] == result.env_steps
    assert all(row["eval_mean"] for row in rows)  # a step env: every point here is scored
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "| median env steps to threshold | median rollouts to threshold, best sample |" in summary
    reached = next((r for r, b in zip((0, 10, 20), best, strict=True) if b >= 90.0), math.inf)
    expected = "∞" if math.isinf(reached) else f"{reached:g}"
    dreps_row = next(line for line in summary.splitlines() if line.startswith("| dreps |"))
    assert dreps_row.split(" | ")[-2] == expected


def test_best_sample_is_the_best_return_sampled_before_each_point(tmp_path: Path) -> None:
    """Point k of a run has seen batches 0..k-1 (none at point 0); the last point every batch."""
    from stable_baselines3.common.callbacks import BaseCallback

    from trainers.experiments.jobs import make_trainer

    config = validate_config(
        {
            "name": "multimodal",
            "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {}},
            "n_rollouts": 10,
            "updates": 3,
            "threshold": -11.53,
            "strategies": {"reps": {"n_reuse": 0}},
        }
    )
    compare(config, tmp_path, seeds=1, jobs=1, progress=False)
    written = [float(row["best_sample"]) for row in read_rows(tmp_path / "curves.csv")]
    batches: list[float] = []

    class Batches(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            batches.append(float(np.max(self.locals["rewards"])))

    make_trainer(config, "reps", 0).learn(30, callback=Batches(), log_interval=0)
    expected = [-math.inf, *np.maximum.accumulate(batches)]
    assert written == pytest.approx(expected, rel=1e-9)


def test_resume_upgrades_a_curves_csv_from_before_best_sample(tmp_path: Path) -> None:
    """A finished run in the previous columns is kept (an empty best sample added), not redone; a best
    sample of NaN or +inf makes a run invalid."""
    from trainers.experiments.resume import Expected, check_finished_rows

    def run(name: str, seed: int, tail: str = "") -> list[str]:
        return [
            f"{name},{seed},{k},{10 * k},{-20.0 + k:.10g},{10 * k},{0.1 * k:.4f},,,{tail}" for k in range(3)
        ]

    path = tmp_path / "curves.csv"
    path.write_text("\n".join([",".join(PREVIOUS_COLUMNS), *run("reps", 0), ""]), encoding="utf-8")
    kept, notes = check_finished_rows(path, Expected(frozenset({"reps"}), 1, 20))
    assert kept == {("reps", 0)} and "predates the best_sample column" in "\n".join(notes)
    assert path.read_text(encoding="utf-8").splitlines() == [",".join(CSV_COLUMNS)] + [
        f"{line}," for line in run("reps", 0)
    ]
    bad = [*run("reps", 0, ",nan"), *run("reps", 1, ",inf"), *run("dreps", 0, ",-inf")]
    path.write_text("\n".join([",".join(CSV_COLUMNS), *bad, ""]), encoding="utf-8")
    kept, notes = check_finished_rows(path, Expected(frozenset({"reps", "dreps"}), 2, 20))
    assert kept == {("dreps", 0)}
    assert "best_sample is nan" in "\n".join(notes) and "best_sample is inf" in "\n".join(notes)
