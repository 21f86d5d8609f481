"""The comparison runner: ``compare --quick`` writes the four outputs with the documented columns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from trainers.experiments.compare import compare, quick_config
from trainers.experiments.config import load_config
from trainers.experiments.jobs import CSV_COLUMNS

#: The Gymnasium-task configs (envs/wrappers.py) run minutes-long episodes and carry ARS instead of the
#: one-step SB3 agents; tests/test_ars.py and tests/test_wrappers.py cover their compare path.
#: bench_*.yaml are fixed-target benchmark configs (trainers/experiments/bench/), not training configs.
GYM_CONFIGS = {"pendulum", "mountaincar", "swimmer", "hopper", "halfcheetah"}
CONFIGS = sorted(
    p
    for p in Path(__file__).resolve().parents[1].joinpath("configs").glob("*.yaml")
    if p.stem not in GYM_CONFIGS and not p.stem.startswith("bench_")
)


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
    budget = 2 * config["n_rollouts"]
    for name in names:
        own = [int(row["rollouts"]) for row in rows if row["strategy"] == name]
        if name == "cmaes":  # pycma's default population: more, smaller updates for the same budget
            step = own[1]
            assert own == [k * step for k in range(len(own))] and own[-2] < budget <= own[-1]
        else:  # the initial policy and two updates of N rollouts
            assert own == [0, config["n_rollouts"], budget], name
    assert len({row["reward"] for row in rows if row["update"] == "0"}) == 1  # one shared start, SB3 too
    sb3 = {"ppo", "sac", "td3", "a2c"}  # their candidates' returns are not seen: no best sample
    assert all((row["best_sample"] == "") == (row["strategy"] in sb3) for row in rows)
    assert all(float(row["wall_time"]) >= 0 and int(row["env_steps"]) >= int(row["rollouts"]) for row in rows)
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    summary = (tmp_path / "summary.md").read_text()
    assert "| strategy | runs | success |" in summary and all(f"| {n} |" in summary for n in names)
    assert_every_run_logged(tmp_path / "tb", names)
    if config["threshold"] is None:
        assert "no success threshold" in summary


def assert_every_run_logged(tb: Path, names: list[str]) -> None:
    """Every strategy's event file holds scalars at its first and last update (not just a header)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    assert sorted(p.name for p in tb.iterdir()) == sorted(f"{name}_seed0_1" for name in names)
    for name in names:
        (events,) = (tb / f"{name}_seed0_1").glob("events.out.tfevents.*")
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        tags = accumulator.Tags()["scalars"]
        assert tags, f"{name}: empty event file"
        steps = {event.step for tag in tags for event in accumulator.Scalars(tag)}
        assert max(steps) >= 100 and len(steps) >= 2, (name, sorted(steps))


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
    from trainers.cli import main

    config = Path(__file__).resolve().parents[1] / "configs" / "multimodal2d.yaml"
    args = ["compare", str(config), "--quick", "--seeds", "1", "--out", str(tmp_path), "--strategy", "reps"]
    assert main([*args, "--strategy", "dreps"]) == 0
    assert {p.name for p in tmp_path.iterdir()} >= {"curves.csv", "curves.png", "summary.md", "tb"}
    assert main(["compare", str(config), "--seeds", "0"]) == 2
    assert main([*args, "--strategy", "dreps"]) == 2  # the folder holds results: --resume or --overwrite
    assert main([*args, "--strategy", "DREPS", "--resume"]) == 0  # both done: nothing to run


def test_command_line_train_also_trains_and_saves_an_sb3_baseline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stable_baselines3 import PPO

    from trainers.cli import main

    config = Path(__file__).resolve().parents[1] / "configs" / "multimodal2d.yaml"
    args = ["train", str(config), "--strategy", "ppo", "--total-timesteps", "200", "--out", str(tmp_path)]
    assert main(args) == 0 and main(args) == 0
    for k in (1, 2):  # the layout --help describes: model.zip, curve.png and events in <name>_seed<N>_<k>/
        run_dir = tmp_path / "multimodal2d" / f"ppo_seed0_{k}"
        assert PPO.load(run_dir / "model.zip").action_space.shape == (2,)
        assert (run_dir / "curve.png").is_file() and any(run_dir.glob("events.out.tfevents.*"))
    assert sorted(p.name for p in (tmp_path / "multimodal2d").iterdir()) == ["ppo_seed0_1", "ppo_seed0_2"]
    assert "ppo: final reward of the policy mean" in capsys.readouterr().out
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
    assert "argv[0]" not in result.stdout
    assert "| a2c | 1 |" in (tmp_path / "summary.md").read_text()
