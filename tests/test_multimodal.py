"""The 2-D task: eq. (12) at known points, Gymnasium and SB3 env checks, batching, rendering, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import dreps_gym  # noqa: F401  (registers the ids)
from envs.multimodal import MultimodalEnv, default_optima, multimodal_reward


def test_reward_equals_eq12_at_known_points() -> None:
    optima = default_optima()
    side = 1.5 * np.sqrt(3.0)
    assert multimodal_reward(optima[0], optima)[0] == pytest.approx(10 * 1.5 - 5 * 2 * side)
    assert multimodal_reward(np.zeros(2), optima)[0] == pytest.approx(-5 * 3 * 1.5)
    point = np.array([3.0, -4.0])
    expected = 10 * 5.0 - 5 * sum(np.linalg.norm(point - p) for p in optima)
    assert multimodal_reward(point, optima)[0] == pytest.approx(expected)
    np.testing.assert_allclose(multimodal_reward(optima, optima), -10.980762113533158)


def test_registered_env_passes_gymnasium_and_sb3_checks() -> None:
    env = gym.make("dreps_gym/Multimodal2D-v0")
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(MultimodalEnv(), warn=False)
    obs, info = env.reset(seed=0)
    assert obs.shape == (1,) and info == {}
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert reward == pytest.approx(-22.5) and terminated and not truncated
    assert info["nearest_optimum"] in (0, 1, 2) and info["clipped"] is False


def test_batch_path_equals_step_path() -> None:
    env = MultimodalEnv()
    thetas = np.random.default_rng(0).normal(size=(20, 2))
    rewards, info = env.evaluate_batch(thetas)
    single = [env.step(theta)[1] for theta in thetas]
    np.testing.assert_allclose(rewards, single, rtol=1e-12)
    assert info["distance"].shape == (20,)


def test_nd_version_and_custom_optima() -> None:
    env = MultimodalEnv(dim=5)
    assert env.action_space.shape == (5,)
    custom = MultimodalEnv(psi=[[1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]])
    # K = 2: the centre term weighs 10K/3 = 20/3 (10 for the paper's K = 3)
    assert custom.optimum_reward == pytest.approx(-5 * np.sqrt(12.0) + 20 / 3 * np.sqrt(3.0))


def test_render_shows_landscape_samples_and_policy() -> None:
    env = MultimodalEnv(render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (256, 256, 3)
    env.evaluate_batch(np.random.default_rng(0).normal(size=(50, 2)))
    env.set_render_policy(np.zeros(2), np.eye(2))
    frame = env.render()
    assert frame.dtype == np.uint8 and (frame == [230, 30, 30]).all(axis=2).sum() > 50
    assert MultimodalEnv().render() is None


def test_clipping_is_reported() -> None:
    _, info = MultimodalEnv().evaluate_batch(np.array([[0.0, 0.0], [100.0, 0.0]]))
    np.testing.assert_array_equal(info["clipped"], [False, True])


@pytest.mark.parametrize(
    ("action", "message"),
    [(np.array([np.nan, 0.0]), "NaN"), (np.zeros(3), "shape"), (np.array([np.inf, 1.0]), "inf")],
)
def test_bad_actions_are_refused(action: np.ndarray, message: str) -> None:
    env = MultimodalEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="psi"):
        MultimodalEnv(psi=[1.0, 2.0])
    with pytest.raises(ValueError, match="render_mode"):
        MultimodalEnv(render_mode="human")
