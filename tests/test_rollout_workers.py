"""The trainer's rollout workers: a bounded ``rollout_workers`` (also in a model file) and a
``rollout_timeout`` that reaches the vector backend's workers, the wrapper's and SB3's sub-processes."""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import faulty_envs
import numpy as np
import pytest

from dreps_gym.limits import DEFAULT_ROLLOUT_TIMEOUT, MAX_WORKERS
from trainers.trainer import EpisodicTrainer


def test_rollout_workers_is_bounded_in_the_constructor() -> None:
    """10**6 was accepted and ended in "Too many open files"."""
    for workers in (MAX_WORKERS + 1, 10**6):
        with pytest.raises(ValueError, match=r"rollout_workers must be an integer >= 1 \(at most 128\)"):
            EpisodicTrainer(None, init_mean=np.zeros(2), rollout_backend="vector", rollout_workers=workers)
    model = EpisodicTrainer(None, init_mean=np.zeros(2), rollout_backend="ray", rollout_workers=MAX_WORKERS)
    assert model.rollout_workers == MAX_WORKERS and model.rollout_timeout == DEFAULT_ROLLOUT_TIMEOUT


def test_a_model_file_cannot_ask_for_more_workers_than_the_bound(tmp_path: Path) -> None:
    EpisodicTrainer(None, init_mean=np.zeros(2), rollout_backend="vector", rollout_workers=3).save(
        tmp_path / "m.zip"
    )
    with zipfile.ZipFile(tmp_path / "m.zip") as source:
        members = {info: source.read(info) for info in source.infolist()}
    with zipfile.ZipFile(tmp_path / "hostile.zip", "w") as target:
        for info, raw in members.items():
            if info.filename == "data.json":
                data = json.loads(raw)
                data["hyperparameters"]["rollout_workers"] = 10**6
                raw = json.dumps(data).encode()
            target.writestr(info, raw)
    with pytest.raises(
        ValueError, match=r"hostile\.zip: hyperparameters: rollout_workers must be .* got 1000000"
    ):
        EpisodicTrainer.load(tmp_path / "hostile.zip")


def test_rollout_timeout_is_checked() -> None:
    for bad in (0, -2.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="rollout_timeout"):
            EpisodicTrainer(None, init_mean=np.zeros(2), rollout_timeout=bad)
    with pytest.raises(TypeError, match="rollout_timeout"):
        EpisodicTrainer(None, init_mean=np.zeros(2), rollout_timeout="10")


def test_the_vector_backend_stops_a_hanging_env_after_the_trainers_timeout() -> None:
    """``AsyncVectorEnv.call`` waited for ever on an env whose step never returns."""
    from envs.wrappers import EpisodicWrapper

    env = EpisodicWrapper(faulty_envs.register("test/Sleepy-v0"), policy="rbf", n_basis=2)
    model = EpisodicTrainer(
        env, strategy="dreps", n_rollouts=4, seed=0, init_mean=0.7, init_std=1e-3,
        rollout_backend="vector", rollout_workers=2, rollout_timeout=2.0,
    )  # fmt: skip
    try:
        started = time.monotonic()
        with pytest.raises(
            TimeoutError, match=r"test/Sleepy-v0: rollout worker \d ran θ #\d+ for more than 2 s"
        ):
            model.learn(4)
        assert time.monotonic() - started < 15
    finally:
        model.env.close()


def _sleepy_batch_env() -> faulty_envs.FaultyBatchEnv:
    return faulty_envs.FaultyBatchEnv()


def test_sub_process_workers_of_a_project_task_time_out_too() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from trainers.rollouts import SubprocBatchEvaluator

    venv = SubprocVecEnv([_sleepy_batch_env, _sleepy_batch_env], start_method="fork")
    try:
        evaluator = SubprocBatchEvaluator(venv, timeout=1.0, env_id="test/SleepyBatch-v0")
        rewards, _ = evaluator.evaluate(np.zeros((4, 1)), with_infos=False)
        assert rewards.tolist() == [0.0] * 4
        thetas = np.zeros((4, 1))
        thetas[3] = 0.7
        with pytest.raises(
            TimeoutError,
            match=r"test/SleepyBatch-v0: sub-process worker 1 did not evaluate its 2 θ within 1 s",
        ):
            evaluator.evaluate(thetas, with_infos=False)
        for process in venv.processes:
            process.join(timeout=10)
            assert not process.is_alive()
    finally:
        venv.close()


def test_train_passes_rollout_timeout_to_the_trainer_which_checks_it(tmp_path: Path, capsys) -> None:
    from trainers.cli import main

    args = ["train", "--env", "Pendulum-v1", "--episodes", "10", "--out", str(tmp_path)]
    assert main([*args, "--rollout-timeout", "0"]) == 2
    assert (
        capsys.readouterr().err
        == "dreps-gym: error: rollout_timeout must be a finite number in (0, inf], got 0.0\n"
    )
