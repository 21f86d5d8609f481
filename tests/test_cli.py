"""The command line and the YAML configs: end-to-end training, help, and key-naming config errors."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from trainers import EpisodicTrainer
from trainers.cli import main
from trainers.experiments.config import (
    EXTRA_STRATEGIES,
    ConfigError,
    known_strategies,
    load_config,
    validate_config,
)
from trainers.strategies import make_strategy

ROOT = Path(__file__).resolve().parents[1]
TINY: dict[str, Any] = {
    "name": "tiny",
    "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {}},
    "n_rollouts": 20,
    "updates": 3,
    "init_std": 1.0,
    "seeds": 2,
    "threshold": -11.53,
    "strategies": {"reps": {"epsilon": 0.5, "n_reuse": 40}, "dreps": {"epsilon": 0.5, "n_reuse": 40}},
}


def write_config(tmp_path: Path, cfg: dict[str, Any], name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg), encoding="utf-8")
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-m", "dreps_gym", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        check=False,
    )


def test_cli_trains_a_tiny_config_end_to_end(tmp_path: Path) -> None:
    config = write_config(tmp_path, TINY)
    result = run_cli("train", str(config), "--seed", "3", "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    for strategy in ("reps", "dreps"):
        run_dir = tmp_path / "out" / "tiny" / f"{strategy}_seed3_1"
        assert f"model saved to {run_dir / 'model.zip'}" in result.stdout
        assert (run_dir / "curve.png").stat().st_size > 5_000
        model = EpisodicTrainer.load(run_dir / "model.zip", env=gym.make("dreps_gym/Multimodal2D-v0"))
        assert model.strategy.name == strategy and model.num_timesteps == 60 and model.seed == 3
        (events,) = run_dir.glob("events.out.tfevents.*")
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        assert {"rollout/ep_rew_mean", "train/kl", "train/guard"} <= set(accumulator.Tags()["scalars"])
    assert "tensorboard --logdir" in result.stdout
    assert (
        "reps: final reward of the policy mean -" in result.stdout
        and "after 60 rollouts (3 updates" in result.stdout
    )


def test_cli_options_select_strategy_and_timesteps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_config(tmp_path, TINY)
    out = tmp_path / "out"
    assert (
        main(["train", str(config), "--strategy", "nDREPS", "--total-timesteps", "40", "--out", str(out)])
        == 0
    )
    model = EpisodicTrainer.load(out / "tiny" / "ndreps_seed0_1" / "model.zip")
    assert model.strategy.name == "ndreps" and model.num_timesteps == 40
    assert not (out / "tiny" / "reps_seed0_1").exists()
    assert "ndreps: final reward of the policy mean" in (out_text := capsys.readouterr().out)
    assert "after 40 rollouts (2 updates" in out_text


def test_cli_same_seed_same_model(tmp_path: Path) -> None:
    config = write_config(tmp_path, {**TINY, "strategies": {"dreps": {}}})
    for _ in range(2):
        assert main(["train", str(config), "--seed", "1", "--out", str(tmp_path / "out")]) == 0
    first, second = (
        EpisodicTrainer.load(tmp_path / "out" / "tiny" / f"dreps_seed1_{k}" / "model.zip") for k in (1, 2)
    )
    np.testing.assert_array_equal(first.strategy.mean, second.strategy.mean)


def test_help_explains_commands_and_config() -> None:
    result = run_cli("--help")
    assert result.returncode == 0
    for text in ("train CONFIG", "validate CONFIG", "tensorboard --logdir", "n_rollouts", "strategies"):
        assert text in result.stdout
    train_help = run_cli("train", "--help").stdout
    for option in ("--strategy", "--seed", "--total-timesteps", "--out"):
        assert option in train_help
    for name in ("reps", "ndreps", "dreps", "cmaes", "random", "ppo", "sac"):
        assert name in result.stdout and name in train_help
    compare_help = " ".join(run_cli("compare", "--help").stdout.split())
    for text in ("--with-sb3", "--job-timeout", "--resume", "--overwrite", "-1 = all cores", "headline.md"):
        assert text in compare_help
    version = run_cli("--version")
    assert version.returncode == 0 and version.stdout.startswith("dreps-gym 0.")


def test_every_command_is_a_registered_module_importing_only_the_standard_library() -> None:
    """The parser has exactly the commands of ``COMMANDS``, each a module's ``add_arguments``/``run``;
    the command modules load no numpy, torch or SB3 until they run (``--help`` stays fast)."""
    import importlib

    from trainers.cli import COMMANDS, build_parser

    parser = build_parser()
    (sub,) = [action for action in parser._actions if isinstance(action, argparse._SubParsersAction)]
    assert list(sub.choices) == [name for name, _, _ in COMMANDS]
    for name, module, _ in COMMANDS:
        command = importlib.import_module(module)
        assert sub.choices[name].get_default("func") is command.run
        assert callable(command.add_arguments)
    modules = [module for _, module, _ in COMMANDS if module.startswith("trainers.experiments.commands.")]
    assert len(modules) == 4  # train, compare, plot, validate
    code = f"import sys; {'; '.join(f'import {m}' for m in modules)}; print(sorted(sys.modules))"
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout
    for heavy in ("'numpy'", "'torch'", "'stable_baselines3'", "'yaml'", "'trainers.experiments.jobs'"):
        assert heavy not in loaded, heavy


def test_user_errors_are_one_line_naming_file_and_key(tmp_path: Path) -> None:
    bad = write_config(
        tmp_path, {**TINY, "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {"colour": 1}}}
    )
    for command in ("validate", "train", "compare"):
        result = (
            run_cli(command, str(bad), "--out", str(tmp_path / "o"))
            if command != "validate"
            else run_cli(command, str(bad))
        )
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert result.stderr.strip().splitlines() == [
            f"dreps-gym: error: {bad}: env.kwargs.colour: unknown keyword "
            "(allowed: psi, dim, render_mode, n_optima, radius)"
        ]
    result = run_cli("train", str(write_config(tmp_path, TINY, "ok.yaml")), "--n-envs", "0")
    assert result.returncode == 2 and result.stderr.startswith("dreps-gym: error: --n-envs: must be >= 1")
    assert not (tmp_path / "o").exists()


def test_a_missing_extra_gives_the_install_hint(tmp_path: Path) -> None:
    """With stable-baselines3 made unimportable, train says which extra to install, in one line."""
    blocker = tmp_path / "blocked" / "stable_baselines3"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'stable_baselines3'\", name='stable_baselines3')\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(blocker.parent), str(ROOT)])}
    command = [sys.executable, "-m", "dreps_gym", "train", str(write_config(tmp_path, TINY))]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, env=env, check=False)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == (
        'dreps-gym: error: stable_baselines3 is not installed; install it with: pip install "dreps-gym[sb3]"'
    )


def test_cli_rejects_an_invalid_config_naming_the_key(tmp_path: Path) -> None:
    config = write_config(tmp_path, {**TINY, "n_rolouts": 20})
    result = run_cli("train", str(config), "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert "cfg.yaml: n_rolouts: unknown key" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_validate_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(ROOT / "configs" / "multimodal2d.yaml")]) == 0
    assert "valid" in capsys.readouterr().out
    bad = write_config(tmp_path, {**TINY, "strategies": {"dreps": {"epsilon": -1}}})
    assert main(["validate", str(bad)]) == 2
    assert "strategies.dreps.epsilon" in capsys.readouterr().err
    assert main(["train", str(bad), "--seed", "-1"]) == 2


# ---------------------------------------------------------------------------------------------- configs
def test_every_shipped_config_is_valid() -> None:
    configs = sorted((ROOT / "configs").glob("*.yaml"))
    assert ROOT / "configs" / "multimodal2d.yaml" in configs
    known = set(known_strategies())
    for path in configs:
        names = set(yaml.safe_load(path.read_text(encoding="utf-8")).get("strategies") or {})
        if path.name == "multimodal2d.yaml" or names <= known:  # baselines need their runner
            load_config(path)


def test_multimodal_config_has_the_paper_settings() -> None:
    cfg = load_config(ROOT / "configs" / "multimodal2d.yaml")
    assert cfg["env"]["id"] == "dreps_gym/Multimodal2D-v0"
    assert (cfg["n_rollouts"], cfg["updates"], cfg["total_timesteps"]) == (100, 40, 4000)
    assert {"reps", "ndreps", "dreps"} <= set(cfg["strategies"])  # plus the baselines
    built = {
        name: make_strategy(name, np.zeros(2), np.eye(2), **cfg["strategies"][name])
        for name in ("reps", "ndreps", "dreps")
    }  # the DREPS entries are the library's defaults: what a user gets
    for strategy in built.values():
        assert strategy.params["epsilon"] == 0.5 and strategy._n_reuse(100) == 400  # type: ignore[attr-defined]
    assert built["ndreps"].params["n_low"] == 3 and built["ndreps"].params["n_high"] == 0
    assert built["dreps"].params["n_low"] == 4 and built["dreps"].params["n_high"] == 1


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"colour": "red"}, "colour: unknown key"),
        ({"name": None}, "name"),
        ({"name": "has space"}, "name"),
        ({"env": {"id": "x", "kwarg": {}}}, "env.kwarg: unknown key"),
        ({"env": {"kwargs": {}}}, "env.id"),
        ({"env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": [1]}}, "env.kwargs"),
        ({"env": {"id": "Multimodal2D-v0"}}, "env.id: 'Multimodal2D-v0' is not a registered"),
        ({"name": ".."}, "name: must be one path component"),
        ({"name": "a/b"}, "name: must be one path component"),
        ({"name": ""}, "name: must be one path component"),
        ({"name": "/abs"}, "name: must be one path component"),
        (
            {"env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {"dim": "three"}}},
            "env.kwargs.dim: must be int",
        ),
        ({"env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {"dimm": 3}}}, "env.kwargs.dimm: unknown"),
        (
            {"env": {"id": "dreps_gym/WamBottles-v0", "kwargs": {"backend": 1}}},
            "env.kwargs.backend: must be str",
        ),
        ({"strategies": {"ppo": {"n_steps": "abc"}}}, "strategies.ppo.n_steps: must be int"),
        ({"strategies": {"ppo": {"n_step": 10}}}, "strategies.ppo.n_step: unknown keyword"),
        ({"strategies": {"ppo": {"env": "x"}}}, "strategies.ppo.env: set by the runner"),
        ({"strategies": {"cmaes": {"cma_options": {"popsiz": 4}}}}, "strategies.cmaes.cma_options.popsiz"),
        ({"plugins": ["no_such_module_here"]}, "plugins[0]: cannot import"),
        ({"plugins": "x"}, "plugins: must be a list"),
        ({"n_rollouts": 0}, "n_rollouts"),
        ({"n_rollouts": 2.5}, "n_rollouts"),
        ({"updates": True}, "updates"),
        ({"init_std": -1.0}, "init_std"),
        ({"init_std": [1.0, "a"]}, "init_std[1]"),
        ({"init_mean": "zero"}, "init_mean"),
        ({"seeds": 0}, "seeds"),
        ({"n_envs": 0}, "n_envs"),
        ({"threshold": "high"}, "threshold"),
        ({"strategies": {}}, "strategies"),
        ({"strategies": {"ppo2": {}}}, "strategies.ppo2"),
        ({"strategies": {"dreps": [1, 2]}}, "strategies.dreps"),
        ({"strategies": {"dreps": {"epsilom": 0.5}}}, "strategies.dreps.epsilom"),
        ({"strategies": {"dreps": {"epsilon": 0.0}}}, "strategies.dreps.epsilon"),
        ({"strategies": {"reps": {"reuse_weighting": "some"}}}, "strategies.reps.reuse_weighting"),
    ],
)
def test_invalid_config_names_the_key(change: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        validate_config({**TINY, **change}, allow_plugins=True)  # plugins allowed: their own checks run


def test_missing_required_key_and_non_mapping() -> None:
    cfg = dict(TINY)
    del cfg["updates"]
    with pytest.raises(ConfigError, match="updates: missing required key"):
        validate_config(cfg)
    with pytest.raises(ConfigError, match="must be a mapping"):
        validate_config([1, 2])


def test_extra_strategies_extend_the_validator() -> None:
    def check(params: Any) -> None:
        if set(params) - {"sigma0"}:
            raise ValueError(f"unknown parameter(s) {sorted(set(params) - {'sigma0'})}")

    EXTRA_STRATEGIES["cmaes_test"] = check
    try:
        assert validate_config({**TINY, "strategies": {"cmaes_test": {"sigma0": 0.5}}})["strategies"]
        with pytest.raises(ConfigError, match=r"strategies\.cmaes_test"):
            validate_config({**TINY, "strategies": {"cmaes_test": {"popsize": 5}}})
    finally:
        del EXTRA_STRATEGIES["cmaes_test"]


def test_bad_yaml_and_missing_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(broken)
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "nope.yaml")


# ---------------------------------------------------------------------------------------------- mistakes
def _marker_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, Path]:
    """A plugin module that leaves a file behind when imported: proof of whether it ran."""
    marker = tmp_path / "imported.txt"
    (tmp_path / "h30_marker_plugin.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('ran')\n", encoding="utf-8"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "h30_marker_plugin", raising=False)
    return "h30_marker_plugin", marker


@pytest.mark.parametrize("command", ["validate", "train", "compare"])
def test_plugins_are_imported_only_with_allow_plugins(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error_line: Callable[[], str]
) -> None:
    module, marker = _marker_plugin(tmp_path, monkeypatch)
    config = write_config(tmp_path, {**TINY, "plugins": [module]})
    out = ["--out", str(tmp_path / "out")] if command != "validate" else []
    assert main([command, str(config), *out]) == 2
    line = error_line()
    assert f"plugins: would import '{module}'" in line and "--allow-plugins" in line
    assert not marker.exists() and not (tmp_path / "out").exists()
    if command == "validate":
        assert main(["validate", str(config), "--allow-plugins"]) == 0
        assert marker.read_text() == "ran"


def test_an_env_id_naming_a_module_needs_allow_plugins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error_line: Callable[[], str]
) -> None:
    module, marker = _marker_plugin(tmp_path, monkeypatch)
    config = write_config(tmp_path, {**TINY, "env": {"id": f"{module}:Nothing-v0"}})
    assert main(["validate", str(config)]) == 2
    assert f"would import the module '{module}'" in error_line()
    assert not marker.exists()


@pytest.mark.parametrize("key", ["init_mean", "init_std"])
def test_validate_checks_a_list_init_against_the_env_dimension(
    key: str, tmp_path: Path, error_line: Callable[[], str]
) -> None:
    config = write_config(tmp_path, {**TINY, key: [0.5, 0.5, 0.5]})
    assert main(["validate", str(config)]) == 2
    assert error_line() == (
        f"dreps-gym: error: {config}: {key}: 3 values, but dreps_gym/Multimodal2D-v0 has 2 policy "
        "parameters (give 2 values, or one number for all)"
    )
    wider = write_config(tmp_path, {**TINY, "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {"dim": 3}}})
    cfg = yaml.safe_load(wider.read_text())
    assert main(["validate", str(write_config(tmp_path, {**cfg, key: [0.5, 0.5, 0.5]}, "wide.yaml"))]) == 0


@pytest.mark.parametrize("command", ["train", "compare", "bench"])
def test_out_onto_an_existing_file_is_one_line(
    command: str, tmp_path: Path, error_line: Callable[[], str]
) -> None:
    taken = tmp_path / "taken"
    taken.write_text("not a folder", encoding="utf-8")
    if command == "bench":
        bench = {
            "name": "tiny",
            "problems": [{"kind": "multimodal", "dim": 2}],
            "strategies": {"random": {"strategy": "random", "n": 10, "params": {}}},
            "seeds": 1,
            "budget_per_dim": 20,
        }
        config = write_config(tmp_path, bench, "bench.yaml")
    else:
        config = write_config(tmp_path, TINY)
    assert main([command, str(config), "--out", str(taken)]) == 2
    assert "taken is a file, not a folder" in error_line()
    assert taken.read_text() == "not a folder"


def test_compare_refuses_a_lock_file_that_is_a_symbolic_link(
    tmp_path: Path, error_line: Callable[[], str]
) -> None:
    """The pid would be written into the link's target: refused, the target untouched."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious", encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".compare.lock").symlink_to(victim)
    config = write_config(tmp_path, TINY)
    assert main(["compare", str(config), "--out", str(out), "--no-progress"]) == 2
    assert "is a symbolic link, never followed" in error_line()
    assert victim.read_text() == "precious" and not (out / "curves.csv").exists()
