"""The comparison runner: ``compare --quick`` writes the four outputs with the documented columns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from trainers.compare import CSV_COLUMNS, compare, quick_config
from trainers.config import load_config

# bench_*.yaml are fixed-target benchmark configs (trainers/benchmark.py), not training configs
_ALL_CONFIGS = Path(__file__).resolve().parents[1].joinpath("configs").glob("*.yaml")
CONFIGS = sorted(p for p in _ALL_CONFIGS if not p.stem.startswith("bench_"))


@pytest.mark.parametrize("config_path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_quick_compare_writes_the_four_outputs(config_path: Path, tmp_path: Path) -> None:
    config = quick_config(load_config(config_path))
    config["updates"] = 2
    names = list(config["strategies"])
    assert {"cmaes", "ppo", "sac", "td3", "a2c"} <= set(names)  # every paper config carries the baselines
    results = compare(config, tmp_path, seeds=1, jobs=2, progress=False)
    assert {r.strategy for r in results} == set(names)
    with (tmp_path / "curves.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == len(names) * 3  # the initial policy and two updates
    assert {row["update"] for row in rows} == {"0", "1", "2"}
    assert [row["rollouts"] for row in rows[:3]] == [
        "0",
        str(config["n_rollouts"]),
        str(2 * config["n_rollouts"]),
    ]
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    summary = (tmp_path / "summary.md").read_text()
    assert "| strategy | runs | success |" in summary and all(f"| {n} |" in summary for n in names)
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))
    if config["threshold"] is None:
        assert "no success threshold" in summary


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


def test_command_line_compare_quick(tmp_path: Path) -> None:
    from dreps_gym.cli import main

    config = Path(__file__).resolve().parents[1] / "configs" / "multimodal2d.yaml"
    args = ["compare", str(config), "--quick", "--seeds", "1", "--out", str(tmp_path), "--strategy", "reps"]
    assert main([*args, "--strategy", "dreps"]) == 0
    assert {p.name for p in tmp_path.iterdir()} >= {"curves.csv", "curves.png", "summary.md", "tb"}
    assert main(["compare", str(config), "--seeds", "0"]) == 2


def test_command_line_train_also_trains_and_saves_an_sb3_baseline(tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    from dreps_gym.cli import main

    config = Path(__file__).resolve().parents[1] / "configs" / "multimodal2d.yaml"
    args = ["train", str(config), "--strategy", "ppo", "--total-timesteps", "200", "--out", str(tmp_path)]
    assert main(args) == 0
    saved = tmp_path / "multimodal2d" / "ppo_seed0" / "model.zip"
    assert PPO.load(saved).action_space.shape == (2,)
    assert main(["train", str(config), "--strategy", "nonsense", "--out", str(tmp_path)]) == 2


def test_sb3_agents_run_in_fresh_worker_processes(tmp_path: Path) -> None:
    """Workers start without our env ids registered: the runner must register them itself."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    command = [sys.executable, "-m", "dreps_gym", "compare", "configs/multimodal2d.yaml", "--quick"]
    command += ["--seeds", "1", "--strategy", "a2c", "--out", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, check=False, cwd=root, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "| a2c | 1 |" in (tmp_path / "summary.md").read_text()
