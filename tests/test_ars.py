"""ARS (sb3-contrib) as a baseline on wrapped envs; SB3 agent defaults that suit the rollout budget."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from trainers.experiments.baselines import agent_defaults, check_agent_params, train_agent

pytest.importorskip("sb3_contrib")
PENDULUM = "dreps_gym/Pendulum-linear-v0"  # 200 steps per episode


def test_ars_trains_on_the_inner_env_with_an_episode_budget_and_a_shared_start(tmp_path: Path) -> None:
    curve = train_agent(
        "ars", PENDULUM, {}, n_rollouts=10, updates=3, seed=0, tensorboard_log=None, params={},
        save_path=tmp_path / "ars.zip", with_env_steps=True,
    )  # fmt: skip
    assert [(episodes, steps) for episodes, _, steps in curve] == [(10 * k, 2000 * k) for k in range(4)]
    env = gym.make(PENDULUM)
    env.reset(seed=0)  # the trainer's first policy-mean rollout: θ = 0 on the first episode seeds
    assert curve[0][1] == env.step(np.zeros(4))[1]  # ARS' zero policy is the same initial point
    again = train_agent("ars", PENDULUM, {}, 10, 3, 0, tensorboard_log=None, params={}, with_env_steps=True)
    assert again == curve
    assert (tmp_path / "ars.zip").is_file()
    stats = np.load(tmp_path / "ars.obs_rms.npz", allow_pickle=False)
    assert stats["mean"].shape == (3,) and float(stats["count"]) > 6000


def test_ars_defaults_put_a_curve_point_at_every_block() -> None:
    assert agent_defaults("ars", 50)["n_delta"] == 5  # 10 episodes per update, 5 updates per block
    assert agent_defaults("ars", 16)["n_delta"] == 8
    assert agent_defaults("ars", 1)["n_delta"] == 1
    with pytest.raises(ValueError, match="n_deltas"):
        check_agent_params("ars", {"n_deltas": 2})


@pytest.mark.parametrize("n_rollouts", [50, 7, 100])
def test_ppo_default_batch_size_divides_the_rollout_buffer(n_rollouts: int) -> None:
    from stable_baselines3 import PPO

    env = gym.make("dreps_gym/Multimodal2D-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's truncated mini-batch warning would fail here
        model = PPO("MlpPolicy", env, device="cpu", **agent_defaults("ppo", n_rollouts))
    assert n_rollouts % model.batch_size == 0 and model.batch_size > 1


def test_sb3_curves_count_the_underlying_env_steps() -> None:
    curve = train_agent("a2c", PENDULUM, {}, 8, 1, 0, tensorboard_log=None, params={}, with_env_steps=True)
    assert [(rollouts, steps) for rollouts, _, steps in curve] == [(0, 0), (8, 1600)]


def test_ars_v1_without_observation_normalisation_runs_from_the_same_start() -> None:
    check_agent_params("ars", {"normalize_observations": False})
    v1 = train_agent("ars", PENDULUM, {}, 4, 1, 0, None, params={"normalize_observations": False})
    v2 = train_agent("ars", PENDULUM, {}, 4, 1, 0, None, params={})
    assert v1[0] == v2[0] and [e for e, _ in v1] == [0, 4]


def test_ars_is_scored_like_every_method_and_its_numpy_map_is_its_policy() -> None:
    """Scores on the evaluation seeds (the zero policy's first score is θ = 0's), and the numpy map that
    scores it fast agrees with ``predict``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from envs.evaluation import evaluate_theta
    from trainers.experiments.baselines import AgentRecord, _ars_action, agent_class, ars_linear_controller

    plan = {"n_episodes": 3, "every": 10, "final_episodes": 5}
    record = AgentRecord()
    train_agent("ars", PENDULUM, {}, 10, 2, 0, None, params={}, evaluation=plan, record=record)
    assert sorted(record.scores) == [0, 10, 20] and record.scores[20][2] == 5
    wrapper = gym.make(PENDULUM).unwrapped
    wrapper.reset(seed=0)
    assert record.scores[0][0] == evaluate_theta(wrapper, np.zeros(4), 3, 0).mean
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    model = agent_class("ars")("LinearPolicy", venv, seed=0, policy_kwargs={"with_bias": True}, device="cpu")
    model.learn(1000)
    linear = ars_linear_controller(model)
    assert linear is not None
    for obs in np.random.default_rng(0).normal(size=(20, 3)):
        normalised = venv.normalize_obs(obs.astype(np.float32))
        assert np.allclose(linear(normalised), _ars_action(model, venv, obs), atol=1e-5)
