"""The episodic wrapper: returns equal a hand-rolled loop, parameter counts, normaliser, checkers, errors."""

from __future__ import annotations

import io
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils import seeding

import dreps_gym  # noqa: F401  (registers the ids)
from envs.policies import make_policy
from envs.wrappers import EpisodicWrapper

PENDULUM = "Pendulum-v1"  # obs 3, action 1, 200 steps: the cheapest task with random start states
THETA = np.array([-0.8, 0.3, -0.2, 0.1])


def hand_rolled_return(env_id: str, seed: int, act: Any) -> tuple[float, np.ndarray]:
    """A plain Gymnasium loop: the return of ``act(obs)`` and the visited states."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    states, total, done = [obs], 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += float(reward)
        states.append(obs)
        done = terminated or truncated
    env.close()
    return total, np.array(states, dtype=np.float64)


def test_return_equals_a_hand_rolled_loop_with_the_documented_seeds_and_normaliser() -> None:
    env = EpisodicWrapper(PENDULUM, policy="linear")
    env.reset(seed=3)
    rng, _ = seeding.np_random(3)  # the wrapper's np_random after reset(seed=3)
    W, b = THETA[:3].reshape(1, 3), THETA[3:]

    seed1 = int(rng.integers(0, 2**31 - 1, size=1)[0])
    expected1, states = hand_rolled_return(PENDULUM, seed1, lambda o: np.clip(W @ o + b, -2.0, 2.0))
    _, reward1, terminated, truncated, info = env.step(THETA)
    assert reward1 == expected1 and terminated and not truncated and info["env_steps"] == 200

    # the second batch sees observations normalised by the first episode's states
    mu, sigma = states.mean(axis=0), states.std(axis=0)
    seed2 = int(rng.integers(0, 2**31 - 1, size=1)[0])
    expected2, _ = hand_rolled_return(
        PENDULUM, seed2, lambda o: np.clip(W @ ((o - mu) / sigma) + b, -2.0, 2.0)
    )
    assert env.step(THETA)[1] == pytest.approx(expected2, rel=1e-12)


def test_same_seed_same_returns_and_common_random_numbers() -> None:
    thetas = np.repeat(THETA[None], 3, axis=0)
    a, b = EpisodicWrapper(PENDULUM), EpisodicWrapper(PENDULUM)
    a.reset(seed=11)
    b.reset(seed=11)
    rewards_a, _ = a.evaluate_batch(thetas)
    np.testing.assert_array_equal(rewards_a, b.evaluate_batch(thetas)[0])
    assert np.all(rewards_a == rewards_a[0])  # shared episode seeds: same θ, same return
    independent = EpisodicWrapper(PENDULUM, common_random_numbers=False)
    independent.reset(seed=11)
    assert len(set(independent.evaluate_batch(thetas)[0])) == 3


def test_n_episodes_averages_and_counts_env_steps() -> None:
    env = EpisodicWrapper(PENDULUM, n_episodes=3, common_random_numbers=False)
    env.reset(seed=0)
    rewards, info = env.evaluate_batch(np.zeros((2, 4)))
    np.testing.assert_array_equal(info["env_steps"], [600, 600])
    assert rewards[0] != rewards[1]


@pytest.mark.parametrize(
    ("policy", "n_basis", "expected"),
    [("linear", 10, 2 * (8 + 1)), ("rbf", 7, 2 * 7), ("dmp", 5, 2 * (5 + 1))],
)
def test_documented_parameter_counts(policy: str, n_basis: int, expected: int) -> None:
    low, high = -np.ones(2), np.ones(2)  # a Swimmer-shaped task: 8 observations, 2 actions
    assert make_policy(policy, 8, low, high, horizon=50, n_basis=n_basis).n_params == expected


def test_parameter_counts_of_the_registered_tasks() -> None:
    assert gym.make("dreps_gym/MountainCarContinuous-linear-v0").action_space.shape == (3,)
    env = gym.make("dreps_gym/Episodic-v0", env_id=PENDULUM, policy="dmp", n_basis=6)
    assert env.action_space.shape == (7,)


def test_time_based_policies_at_zero_and_a_callable_policy_match_the_linear_one() -> None:
    """θ = 0 is the zero action for linear, RBF and DMP; a callable W·obs + b equals raw-obs linear."""
    returns = []
    for policy in ("linear", "rbf", "dmp"):
        env = EpisodicWrapper(PENDULUM, policy=policy, n_basis=5)
        env.reset(seed=2)
        returns.append(env.step(np.zeros(env.param_dim))[1])
    assert returns[0] == returns[1] == returns[2]

    raw = EpisodicWrapper(PENDULUM, normalize_observations=False)
    custom = EpisodicWrapper(PENDULUM, policy=lambda th, obs: th[:3] @ obs + th[3], n_params=4)
    for env in (raw, custom):
        env.reset(seed=5)
    for _ in range(2):
        assert raw.step(THETA)[1] == custom.step(THETA)[1]


def test_rbf_trajectory_is_open_loop_and_smooth() -> None:
    policy = make_policy("rbf", 3, -2 * np.ones(1), 2 * np.ones(1), horizon=200, n_basis=4)
    actions = policy.start(np.array([1.0, -1.0, 0.5, 3.0]))
    assert actions.shape == (200, 1) and np.all(np.abs(actions) <= 2.0)
    assert np.max(np.abs(np.diff(actions[:, 0]))) < 0.1
    assert actions[-1, 0] == 2.0  # dominated by the last weight (3), clipped to the bound
    np.testing.assert_allclose(policy.start(np.full(4, 0.7)), 0.7, rtol=1e-12)  # normalised basis


def test_normaliser_state_saves_and_loads_exactly() -> None:
    source = EpisodicWrapper(PENDULUM)
    source.reset(seed=0)
    source.evaluate_batch(np.random.default_rng(0).normal(size=(3, 4)))
    buffer = io.BytesIO()
    np.savez(buffer, **source.get_normalizer_state())
    buffer.seek(0)
    loaded = dict(np.load(buffer, allow_pickle=False))
    target = EpisodicWrapper(PENDULUM)
    target.reset(seed=9)  # a seeded reset empties the normaliser: restore after it
    target.set_normalizer_state(loaded)
    for key, value in source.get_normalizer_state().items():
        np.testing.assert_array_equal(target.get_normalizer_state()[key], value)
    assert target.get_normalizer_state()["count"] == 3 * 201
    source.np_random, _ = seeding.np_random(9)  # same episode seeds, normaliser kept
    np.testing.assert_array_equal(source.evaluate_batch(THETA)[0], target.evaluate_batch(THETA)[0])
    frozen = target.get_normalizer_state()
    target.update_normalizer = False
    target.evaluate_batch(THETA)
    np.testing.assert_array_equal(target.get_normalizer_state()["m2"], frozen["m2"])
    target.reset()  # an unseeded reset (every episode of a trainer) keeps the statistics
    assert target.get_normalizer_state()["count"] > 3 * 201
    target.reset(seed=0)
    assert target.get_normalizer_state()["count"] == 0
    with pytest.raises(ValueError, match="shape"):
        target.set_normalizer_state({"count": 1.0, "mean": np.zeros(2), "m2": np.zeros(2)})
    with pytest.raises(ValueError, match="m2"):
        target.set_normalizer_state({"count": 1.0, "mean": np.zeros(3), "m2": -np.ones(3)})


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_batches_equal_the_sequential_ones(mode: str) -> None:
    thetas = np.random.default_rng(1).normal(size=(5, 4))
    sequential = EpisodicWrapper(PENDULUM)
    vector = EpisodicWrapper(PENDULUM, vectorization_mode=mode, num_workers=2, progress_bar=True)
    try:
        for env in (sequential, vector):
            env.reset(seed=4)
        for _ in range(2):  # the second batch also checks the merged normaliser
            expected, info = sequential.evaluate_batch(thetas)
            got, vector_info = vector.evaluate_batch(thetas)
            np.testing.assert_array_equal(got, expected)
            np.testing.assert_array_equal(vector_info["env_steps"], info["env_steps"])
        np.testing.assert_array_equal(
            vector.get_normalizer_state()["m2"], sequential.get_normalizer_state()["m2"]
        )
    finally:
        vector.close()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"env_id": PENDULUM, "policy": "linear"},
        {"env_id": PENDULUM, "policy": "rbf", "n_basis": 4},
        {"env_id": "MountainCarContinuous-v0", "policy": "dmp", "n_basis": 4},
    ],
)
def test_gymnasium_and_sb3_env_checkers_pass(kwargs: dict[str, Any]) -> None:
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("dreps_gym/Episodic-v0", **kwargs)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


class _ImageObsEnv(gym.Env[np.ndarray, np.ndarray]):
    """A tiny env with a 2-D observation, to check the wrapper refuses it."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2, 2))
    action_space = spaces.Box(-1.0, 1.0, shape=(1,))


def test_bad_envs_and_options_get_clear_errors() -> None:
    with pytest.raises(ValueError, match=r"action_space must be a gymnasium\.spaces\.Box"):
        EpisodicWrapper("CartPole-v1")
    with pytest.raises(ValueError, match="observation_space must be a 1-D Box"):
        EpisodicWrapper(_ImageObsEnv(), max_episode_steps=10)
    with pytest.raises(ValueError, match="max_episode_steps"):
        EpisodicWrapper(gym.make(PENDULUM).unwrapped)  # no TimeLimit: an episode could run forever
    with pytest.raises(ValueError, match="n_params"):
        EpisodicWrapper(PENDULUM, policy=lambda th, obs: th)
    with pytest.raises(ValueError, match="vectorization_mode"):
        EpisodicWrapper(PENDULUM, vectorization_mode="ray")
    with pytest.raises(ValueError, match="policy must be"):
        EpisodicWrapper(PENDULUM, policy="mlp")
    with pytest.raises(TypeError, match="env_id"):
        gym.make("dreps_gym/Episodic-v0", env_id=3)
    env = EpisodicWrapper(PENDULUM)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([np.nan, 0.0, 0.0, 0.0]))
    bad_callable = EpisodicWrapper(PENDULUM, policy=lambda th, obs: np.zeros(3), n_params=2)
    bad_callable.reset(seed=0)
    with pytest.raises(ValueError, match="1 finite numbers"):
        bad_callable.step(np.zeros(2))


def test_the_trainer_runs_dreps_on_a_wrapped_env_reproducibly() -> None:
    from trainers.trainer import EpisodicTrainer

    def final_mean(seed: int) -> tuple[float, np.ndarray]:
        model = EpisodicTrainer("dreps_gym/Pendulum-linear-v0", strategy="dreps", n_rollouts=6, seed=seed)
        model.learn(12)
        count = model.get_env().envs[0].unwrapped.get_normalizer_state()["count"]
        return model.policy_mean_reward(), count

    first, count = final_mean(0)
    assert final_mean(0) == (first, count) and np.isfinite(first)
    assert count == 2 * 7 * 201  # two batches of 6 rollouts plus the policy mean, 201 states each


def test_the_mujoco_swimmer_task_has_18_parameters_and_passes_the_checker() -> None:
    pytest.importorskip("mujoco")
    from gymnasium.utils.env_checker import check_env as gym_check_env

    env = gym.make("dreps_gym/Swimmer-linear-v0")
    assert env.action_space.shape == (18,)  # 2 actions x (8 observations + 1)
    gym_check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    assert env.step(np.zeros(18))[4]["env_steps"] == 1000


def test_a_model_file_carries_the_observation_normaliser(tmp_path: Any) -> None:
    """The linear policy's running statistics are part of what a trained model is: save and load keep
    them exactly (load's seeded reset would otherwise start them afresh), and learning goes on from them."""
    from trainers import DREPS

    model = DREPS("dreps_gym/MountainCarContinuous-linear-v0", n_rollouts=4, n_reuse=8, seed=0)
    model.learn(total_timesteps=8)
    saved = model.get_env().envs[0].unwrapped.get_normalizer_state()
    assert saved["count"] > 0
    model.save(tmp_path / "m.zip")
    loaded = DREPS.load(tmp_path / "m.zip", env="dreps_gym/MountainCarContinuous-linear-v0")
    restored = loaded.get_env().envs[0].unwrapped.get_normalizer_state()
    for key, value in saved.items():
        np.testing.assert_array_equal(restored[key], value)
    loaded.learn(total_timesteps=4, reset_num_timesteps=False)  # learning goes on from the saved statistics
    grown = loaded.get_env().envs[0].unwrapped.get_normalizer_state()["count"]
    assert grown > saved["count"]
