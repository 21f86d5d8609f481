"""``train --env ID``: the per-env table, the fallback rule for ids it lacks, and ``--params`` overrides."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from trainers.cli import main
from trainers.experiments.config import ConfigError
from trainers.experiments.zoo import (
    SECTIONS,
    fallback_row,
    load_table,
    parse_params,
    zoo_config,
)

#: The envs the table must cover.
COVERED = (
    "Pendulum-v1", "MountainCarContinuous-v0", "InvertedPendulum-v5", "InvertedDoublePendulum-v5",
    "Reacher-v5", "Swimmer-v5", "Hopper-v5", "HalfCheetah-v5", "Walker2d-v5", "LunarLanderContinuous-v3",
)  # fmt: skip


def test_the_table_covers_the_promised_envs_and_every_row_builds_a_config() -> None:
    table = load_table()
    assert set(COVERED) <= set(table)
    for env_id in table:
        for strategy in ("dreps", "reps", "cmaes", "random"):
            config, source = zoo_config(env_id, strategy)
            assert source == "table"
            assert config["env"] == {
                "id": "dreps_gym/Episodic-v0",
                "kwargs": {"env_id": env_id, **_wrapper_part(table[env_id])},
            }
            assert config["total_timesteps"] == table[env_id]["episodes"]
            assert config["n_rollouts"] * config["updates"] >= config["total_timesteps"]


def _wrapper_part(row: dict) -> dict:
    from trainers.experiments.zoo import WRAPPER_KEYS

    return {k: v for k, v in row.items() if k in WRAPPER_KEYS}


def test_params_override_the_row_and_land_where_they_belong() -> None:
    params = parse_params(["init_std:0.25", "n_reuse:7", "policy:rbf", "n_rollouts:12", "epsilon:0.3"])
    assert params == {"init_std": 0.25, "n_reuse": 7, "policy": "rbf", "n_rollouts": 12, "epsilon": 0.3}
    config, _ = zoo_config("Pendulum-v1", "dreps", episodes=50, params=params)
    assert config["init_std"] == 0.25 and config["n_rollouts"] == 12
    assert config["env"]["kwargs"]["policy"] == "rbf"
    assert config["strategies"] == {"dreps": {"n_reuse": 7, "epsilon": 0.3}}
    assert config["total_timesteps"] == 50 and config["updates"] == math.ceil(50 / 12)


def test_bad_requests_name_what_is_wrong() -> None:
    with pytest.raises(ValueError, match="key:value"):
        parse_params(["init_std=0.3"])
    with pytest.raises(ValueError, match="did you mean 'Pendulum-v1'"):
        zoo_config("pendulum-v1", "dreps")
    with pytest.raises(ValueError, match="Box action space"):
        zoo_config("CartPole-v1", "dreps")
    with pytest.raises(ValueError, match=r"configs/multimodal2d\.yaml"):
        zoo_config("dreps_gym/Multimodal2D-v0", "dreps")
    with pytest.raises(ConfigError, match="not_a_parameter"):
        zoo_config("Pendulum-v1", "dreps", params={"not_a_parameter": 1})
    with pytest.raises(ValueError, match="episodes"):
        zoo_config("Pendulum-v1", "dreps", episodes=0)


def test_a_row_with_an_unknown_key_is_refused(tmp_path: Path) -> None:
    table = tmp_path / "t.yml"
    table.write_text("Pendulum-v1: {policy: linear, n_rolouts: 10}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="n_rolouts: unknown key"):
        zoo_config("Pendulum-v1", "dreps", table_path=table)


def test_the_fallback_rule_reads_the_action_bounds_and_the_observation_scale() -> None:
    # MountainCarContinuous: 2 observations of raw scale < 1, one action in [-1, 1]: D = 3
    row = fallback_row("MountainCarContinuous-v0")
    assert row["policy"] == "linear" and row["normalize_observations"] is True
    assert row["n_rollouts"] == 10 and row["episodes"] == 1000 and row["threshold"] == 90.0
    assert row["init_std"] == pytest.approx(0.5 * 1.0 / math.sqrt(3), rel=1e-2)
    assert row["reps"] == {"n_reuse": 40} and "dreps" not in row  # DREPS keeps its own reuse (4N)
    # Pendulum: actions in [-2, 2] (h = 2), angular velocity up to 8: the raw scale shrinks the spread
    pendulum = fallback_row("Pendulum-v1")
    assert pendulum["init_std"] < 0.5 * 2.0 / math.sqrt(4)
    assert set(pendulum) - {"threshold"} <= {*SECTIONS, *row}


def test_the_zoo_command_trains_an_env_outside_the_table(tmp_path: Path, capsys) -> None:
    pytest.importorskip("Box2D")  # the box2d extra
    assert "BipedalWalker-v3" not in load_table()
    args = ["train", "--env", "BipedalWalker-v3", "--episodes", "17", "--seed", "0", "--out", str(tmp_path)]
    assert main([*args, "--params", "max_episode_steps:100"]) == 0
    printed = capsys.readouterr().out
    assert "BipedalWalker-v3 (fallback rule)" in printed and "N = 17" in printed
    assert "dreps: final reward of the policy mean" in printed
    assert (tmp_path / "BipedalWalker-v3" / "dreps_seed0_1" / "model.zip").is_file()


def test_zoo_train_then_replay(tmp_path: Path, capsys) -> None:
    args = ["train", "--env", "Pendulum-v1", "--strategy", "reps", "--episodes", "20", "--out", str(tmp_path)]
    assert main(args) == 0
    assert "Pendulum-v1 (table)" in capsys.readouterr().out
    model = tmp_path / "Pendulum-v1" / "reps_seed0_1" / "model.zip"
    gif = tmp_path / "pendulum.gif"
    assert main(["replay", str(model), "--out", str(gif), "--frames", "4", "--n-episodes", "2"]) == 0
    printed = capsys.readouterr().out
    assert "policy mean over 2 evaluation episodes" in printed and gif.is_file()


def test_train_refuses_mixed_forms(capsys) -> None:
    assert main(["train", "configs/pendulum.yaml", "--env", "Pendulum-v1"]) == 2
    assert main(["train", "configs/pendulum.yaml", "--episodes", "10"]) == 2
    assert main(["train"]) == 2
    assert main(["train", "--env", "Pendulum-v1", "--strategy", "reps", "--strategy", "dreps"]) == 2
    err = capsys.readouterr().err
    assert "not both" in err and "--episodes: only with --env" in err and "one --strategy" in err
