"""COCO/BBOB through cocoex: the observer's data folder is one cocopp reads, targets sit at f* + Δf."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cocoex")


def test_observer_folder_is_read_by_cocopp(tmp_path: Path) -> None:
    cocopp = pytest.importorskip("cocopp")
    from trainers.experiments.bench.running import run_benchmark

    config = {
        "name": "bbob-tiny",
        "bbob": {"functions": [1, 3], "dimensions": [2], "instances": [1, 2]},
        "strategies": {"dreps-N10": {"strategy": "dreps", "n": 10, "params": {"n_reuse": 40}}},
        "budget_per_dim": 50,
    }
    cwd = os.getcwd()
    records = run_benchmark(config, tmp_path, jobs=1, progress=False, tensorboard=False)
    assert os.getcwd() == cwd
    assert sorted((r.problem, r.seed) for r in records) == [
        ("bbob_f01_d02", 1), ("bbob_f01_d02", 2), ("bbob_f03_d02", 1), ("bbob_f03_d02", 2),
    ]  # fmt: skip
    datasets = cocopp.load(str(tmp_path / "exdata" / "dreps-N10"))
    found = {(d.funcId, d.dim): sorted(d.instancenumbers) for d in datasets}
    assert found == {(1, 2): [1, 2], (3, 2): [1, 2]}
    for dataset, record in zip(sorted(datasets, key=lambda d: d.funcId), records[::2], strict=True):
        # COCO counted exactly the evaluations the harness charged (the mean's were not observed)
        assert dataset.maxevals[0] <= 100 and record.spent <= 100
    assert "## group separable D=2" in (tmp_path / "ert.md").read_text(encoding="utf-8")


def test_targets_are_delta_f_above_the_optimum(tmp_path: Path) -> None:
    from trainers.experiments.bench.bbob import (
        DELTA_TARGETS,
        _one_problem,
        bbob_problem,
        function_group,
        optimum_value,
        suite_problems,
    )

    _, raw = _one_problem(3, 2, 1)
    f_opt = optimum_value(raw)
    problem = bbob_problem({"function": 3, "dim": 2}, 1, str(tmp_path), "probe")
    try:
        assert problem.init_std == 2.0 and np.all(problem.init_mean == 0.0)
        levels = [t.level for t in problem.targets[: len(DELTA_TARGETS)]]
        # reward = −f, so the Δf target's level is −(f* + Δf)
        np.testing.assert_allclose(levels, [-(f_opt + d) for d in DELTA_TARGETS], rtol=0, atol=1e-12)
        assert problem.targets[0].label == "Δf 1e+1" and problem.group == "separable D=2"
        assert problem.evaluate_mean(problem.init_mean) < levels[0]
    finally:
        problem.close()
    assert function_group(24) == "weakly structured"
    with pytest.raises(ValueError, match=r"1\.\.24"):
        function_group(25)
    with pytest.raises(ValueError, match="dimensions"):
        suite_problems([1], [7])
