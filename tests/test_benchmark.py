"""The fixed-target harness: ERT, quantiles and ECDF against hand-worked values, targets, determinism,
resume and the ``bench`` command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from envs.functions import FUNCTIONS, make_function
from trainers.experiments.bench.config import default_popsize
from trainers.experiments.bench.problems import precision_targets
from trainers.experiments.bench.records import RunRecord
from trainers.experiments.bench.reports import ert_markdown, headline_markdown, ratio_markdown
from trainers.experiments.bench.running import build_problem, run_benchmark, run_one
from trainers.experiments.bench.statistics import ecdf, ert, runtime_quantiles, triples


def _record(
    problem: str, strategy: str, seed: int, dim: int, hits: list[int | None], spent: int
) -> RunRecord:
    record = RunRecord(problem, "g", dim, strategy, seed, budget=1000, spent=spent)
    record.targets = [(f"t{i}", float(-i)) for i in range(len(hits))]
    record.hits_mean, record.hits_best = hits, hits
    return record


def test_ert_by_hand() -> None:
    # successes hit at 100 and 300; the failure spent 1000: (100 + 1000 + 300) / 2
    assert ert([100, None, 300], [500, 1000, 400]) == pytest.approx(700.0)
    assert ert([None, None], [10, 20]) == math.inf
    assert ert([0], [50]) == 0.0


def test_quantiles_count_failures_as_infinite() -> None:
    assert runtime_quantiles([100, None, 300, 200]) == (100.0, 200.0, 300.0)
    assert runtime_quantiles([None, None, 5]) == (5.0, math.inf, math.inf)


def test_ecdf_by_hand() -> None:
    x, y = ecdf([1.0, math.inf, 3.0, 2.0])
    np.testing.assert_array_equal(x, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(y, [0.25, 0.5, 0.75])


def test_triples_divide_by_dimension_and_pool_problems() -> None:
    records = [
        _record("a", "s", 0, 2, [10, None], 100),
        _record("b", "s", 0, 5, [50, 100], 200),
        _record("a", "r", 0, 2, [None, None], 100),
    ]
    per = triples(records)
    assert sorted(per["s"]) == [5.0, 10.0, 20.0, math.inf]
    _, y = ecdf(per["s"])
    np.testing.assert_allclose(y, [0.25, 0.5, 0.75])
    assert per["r"] == [math.inf, math.inf]
    # pooled group ERT / D for target t0: (10/2 + 50/5) / 2 successes = 7.5; t1: (100/2 + 100/5) / 1 = 70
    text = ert_markdown(records, {"name": "x", "budget_per_dim": 1}, {"g": {"a", "b"}}, ["s", "r"], 1.0, 1)
    group_rows = text.split("## group g")[1]
    assert "| s | 7.5 (2/2) | 70 (1/2) |" in group_rows
    assert "| r | ∞ (0/1) | ∞ (0/1) |" in group_rows
    headline = headline_markdown(records, {"g": {"a", "b"}}, ["s", "r"], ["t0"])
    # the group column pools per dimension (7.5 as above); a problem's column is in rollouts
    assert "| s | 7.5 (2/2) | 10 (1/1) | 50 (1/1) |" in headline
    assert "| r | ∞ (0/1) | ∞ (0/1) | – |" in headline


def test_ratios_by_hand() -> None:
    records = [
        _record("a", "s", 0, 2, [10, None], 100),
        _record("a", "r", 0, 2, [20, None], 100),
        _record("a", "q", 0, 2, [40, 60], 100),
        _record("a", "never", 0, 2, [None, None], 100),
    ]
    ratios = [
        {"name": "s/r", "strategy": "s", "reference": ["r"]},
        {"name": "s/best", "strategy": ["s"], "reference": ["q", "r"]},
        {"strategy": "never", "reference": "r"},
    ]
    text = ratio_markdown(records, {"g": {"a"}}, ratios, ["t0", "t1"])
    # t0: ERT/D s = 5, r = 10, q = 20 -> s/r 0.5, s/best(r) 0.5; never/r ∞
    assert "| s/r | s/best | never / r |" in text
    assert "| g | 0.50 (1 : 1) | 0.50 (1 : 1) | ∞ (0 : 1) |" in text.split("## target t1")[0]
    # t1: only q succeeds (ERT/D 30): s/r "–", s/best ∞, never/r "–"
    assert "| g | – (0 : 0) | ∞ (0 : 1) | – (0 : 0) |" in text.split("## target t1")[1]
    only_strategy = ratio_markdown(records, {"g": {"a"}}, [{"strategy": "q", "reference": "r"}], ["t1"])
    assert "| g | 0 (1 : 0) |" in only_strategy


def test_merged_groups_pool_their_parts() -> None:
    from trainers.experiments.bench.reports import _groups

    records = [_record("a", "s", 0, 2, [10], 100), _record("b", "s", 0, 5, [50], 200)]
    records[1].group = "h"
    groups = _groups(records, {"merged_groups": {"both": ["g", "h"], "none": ["missing"]}})
    assert groups == {"g": {"a"}, "h": {"b"}, "both": {"a", "b"}, "none": set()}


def test_ratio_config_is_checked() -> None:
    from trainers.experiments.bench.config import normalise_config

    base = {"problems": [{"kind": "multimodal"}], "strategies": {"a": {"strategy": "reps"}}}
    normalise_config({**base, "ratios": [{"strategy": "a", "reference": ["a"]}]})
    with pytest.raises(ValueError, match="unknown strategies"):
        normalise_config({**base, "ratios": [{"strategy": "a", "reference": ["b"]}]})
    with pytest.raises(ValueError, match="'strategy' and 'reference'"):
        normalise_config({**base, "ratios": [{"strategy": "a"}]})


def test_precision_targets() -> None:
    targets = precision_targets(-20.0, 0.0, (0.05, 0.01))
    assert [t.label for t in targets] == ["5%", "1%"]
    assert [t.level for t in targets] == pytest.approx([-1.0, -0.2])
    with pytest.raises(ValueError, match="optimum"):
        precision_targets(0.0, -1.0)
    with pytest.raises(ValueError, match="precisions"):
        precision_targets(-1.0, 0.0, (1.5,))


@pytest.mark.parametrize("name", FUNCTIONS)
def test_functions_peak_at_their_optimum(name: str) -> None:
    function = make_function(name, 3)
    rng = np.random.default_rng(0)
    nearby = function.optimum + 1e-3 * rng.standard_normal((50, 3))
    assert function(function.optimum[None])[0] == pytest.approx(function.optimum_reward, abs=1e-9)
    assert np.all(function(nearby) <= function.optimum_reward + 1e-12)


def test_functions_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="unknown function"):
        make_function("nope", 2)
    with pytest.raises(ValueError, match="shape"):
        make_function("sphere", 2)(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="dim"):
        make_function("sphere", 0)


def test_paper_task_optimum_and_nd_layout() -> None:
    from envs.multimodal import MultimodalEnv

    for dim, n_optima in ((5, 3), (5, 5), (10, 5)):  # the harness' optimum is the env's
        problem = build_problem({"kind": "multimodal", "dim": dim, "n_optima": n_optima})
        optimum = MultimodalEnv(dim=dim, n_optima=n_optima).optimum_reward
        assert problem.targets[-1].level <= optimum + 1e-6
    problem = build_problem({"kind": "multimodal", "dim": 2})
    assert problem.targets[0].label == "5%"
    # eq. (12) with the triangle peaks at the optima: ≈ -10.98
    top = problem.targets[-1].level
    assert -11.0 < top < -10.97


def test_run_is_seeded_and_hits_are_ordered() -> None:
    problem = build_problem({"kind": "function", "function": "sphere", "dim": 2, "init_mean": 3.0})
    spec = {"strategy": "cmaes", "n": "default", "params": {}}
    first, _ = run_one(problem, spec, "cmaes-default", 3, 400)
    again, _ = run_one(problem, spec, "cmaes-default", 3, 400)
    assert first.hits_mean == again.hits_mean and first.spent == again.spent
    assert default_popsize(2) == 6 and first.spent % 6 == 0 and first.spent <= 400
    hits = [h for h in first.hits_mean if h is not None]
    assert hits == sorted(hits) and len(hits) == 4  # CMA-ES solves the sphere to 0.01 %
    best = [h for h in first.hits_best if h is not None]
    assert best == sorted(best)


def _config() -> dict:
    return {
        "name": "tiny",
        "problems": [
            {"kind": "multimodal", "dim": 2},
            {"kind": "function", "function": "rastrigin", "dim": 2, "init_mean": 2.0},
        ],
        "strategies": {
            "dreps-N10": {"strategy": "dreps", "n": 10, "params": {"n_reuse": 40}},
            "cmaes-default": {"strategy": "cmaes", "n": "default", "params": {}},
            "random": {"strategy": "random", "n": 10, "params": {}},
        },
        "seeds": 2,
        "budget_per_dim": 40,
    }


def test_resume_gives_identical_numbers(tmp_path: Path) -> None:
    full = tmp_path / "full"
    run_benchmark(_config(), full, jobs=1, progress=False, tensorboard=False)
    part = tmp_path / "part"
    run_benchmark(_config(), part, jobs=1, progress=False, tensorboard=False)
    lines = (part / "runs.jsonl").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 12
    # interrupted after 7 runs, the 8th torn mid-line
    (part / "runs.jsonl").write_text("\n".join(lines[:7]) + "\n" + lines[7][:30], encoding="utf-8")
    records = run_benchmark(_config(), part, jobs=1, progress=False, tensorboard=False, resume=True)
    assert len(records) == 12
    assert (part / "results.csv").read_text() == (full / "results.csv").read_text()
    kept = [json.loads(line) for line in (part / "runs.jsonl").read_text().splitlines()[:7]]
    assert kept == [json.loads(line) for line in lines[:7]]
    for name in ("ert.md", "ecdf.png", "curves.csv"):
        assert (part / name).stat().st_size > 0


def test_config_errors() -> None:
    from trainers.experiments.bench.config import normalise_config

    with pytest.raises(ValueError, match="problems"):
        normalise_config({"problems": []})
    with pytest.raises(ValueError, match="budget_per_dim"):
        normalise_config({"problems": [{"kind": "multimodal"}], "budget_per_dim": float("nan")})
    with pytest.raises(ValueError, match="kind"):
        build_problem({"kind": "teapot"})


def test_bench_cli_end_to_end(tmp_path: Path) -> None:
    import yaml

    from trainers.cli import main

    config = _config()
    config["seeds"] = 1
    config["strategies"] = {k: v for k, v in config["strategies"].items() if k != "random"}
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["bench", str(path), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    text = (out / "ert.md").read_text(encoding="utf-8")
    assert "## multimodal_d2_k3 (D = 2)" in text and "| dreps-N10 |" in text
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    assert main(["bench", str(tmp_path / "missing.yaml")]) == 2


def test_premature_collapse_is_detected_and_ends_the_run() -> None:
    # REPS at N = 10 on the 5-D task freezes within ~110 updates, short of the finest target
    problem = build_problem({"kind": "multimodal", "dim": 5, "n_optima": 3})
    spec = {"strategy": "reps", "n": 10, "params": {"n_reuse": 40}}
    record, curve = run_one(problem, spec, "reps-N10", 0, 2500)
    assert record.stop == "collapsed" and record.collapsed and record.hits_mean[-1] is None
    assert record.spent < 2500 and curve.rows[-1][4] < 1e-8 * curve.rows[0][4]
    assert sum(record.guards.values()) == record.updates
