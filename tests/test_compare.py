"""The comparison runner: ``compare --quick`` writes the four outputs with the documented columns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

import trainers.baselines
from trainers.compare import CSV_COLUMNS, compare, quick_config
from trainers.config import load_config

CONFIGS = sorted(Path(__file__).resolve().parents[1].joinpath("configs").glob("*.yaml"))


@pytest.mark.parametrize("config_path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_quick_compare_writes_the_four_outputs(config_path: Path, tmp_path: Path) -> None:
    config = quick_config(load_config(config_path))
    config["updates"] = 2
    episodic = [name for name in config["strategies"] if name not in trainers.baselines.SB3_AGENTS]
    results = compare(config, tmp_path, seeds=1, jobs=2, progress=False, strategies=episodic)
    assert {r.strategy for r in results} == set(episodic)
    with (tmp_path / "curves.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == len(episodic) * 3  # the initial policy and two updates
    assert {row["update"] for row in rows} == {"0", "1", "2"}
    assert [row["rollouts"] for row in rows[:3]] == [
        "0",
        str(config["n_rollouts"]),
        str(2 * config["n_rollouts"]),
    ]
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    summary = (tmp_path / "summary.md").read_text()
    assert "| strategy | runs | success |" in summary and all(f"| {n} |" in summary for n in episodic)
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))


def test_unknown_strategy_is_refused(tmp_path: Path) -> None:
    config = quick_config(load_config(CONFIGS[0]))
    with pytest.raises(ValueError, match="not in the config"):
        compare(config, tmp_path, strategies=["nope"], progress=False)


def test_ray_backend_gives_the_same_runs_as_loky(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    import ray

    config = quick_config(load_config(CONFIGS[0]))
    config["updates"] = 2
    kwargs = {"seeds": 1, "jobs": 2, "progress": False, "strategies": ["reps", "dreps"]}
    local = compare(config, tmp_path / "loky", **kwargs)
    try:
        on_ray = compare(config, tmp_path / "ray", backend="ray", **kwargs)
    finally:
        ray.shutdown()
    assert [r.curve for r in on_ray] == [r.curve for r in local]
    assert (tmp_path / "ray" / "summary.md").is_file()
