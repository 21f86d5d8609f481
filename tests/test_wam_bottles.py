"""``dreps_gym/WamBottles-v0``: rewards of the paper's eq. (13)/(14), both backends, Gymnasium/SB3 checks,
determinism, input validation and clean PyBullet shutdown."""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pybullet
import pytest
from conftest import assert_passes_env_checkers
from pybullet_utils import bullet_client

from envs.wam.bottles import WamBottlesEnv

N_BASIS = 10


def _theta(lateral: list[float]) -> np.ndarray:
    """A parameter vector moving only the DoF across the start–goal line (+ = towards the robot)."""
    theta = np.zeros(2 * N_BASIS)
    theta[N_BASIS:] = lateral
    return theta


#: Paths with at least 2 cm between the tool and every bottle's expanded disc, or clear hits,
#: so that physics and geometry must agree on them.
PATHS = {
    "straight": _theta([0.0] * 10),
    "left_of_both": _theta([2.0] * 10),
    "right_of_both": _theta([-2.0] * 10),
    "s_between": _theta([1.5, 2, 2, 1, -1, -2, -2, -1.5, -1, 0]),
    "hits_first_only": _theta([0, 0, 0, 0, 0.5, 2, 2, 2, 1, 0]),
}
EXPECTED_DOWN = {
    "straight": [True, True],
    "left_of_both": [False, False],
    "right_of_both": [False, False],
    "s_between": [False, False],
    "hits_first_only": [True, False],
}


def _reset_env(backend: str) -> Iterator[WamBottlesEnv]:
    env = WamBottlesEnv(backend=backend)
    env.reset(seed=0)
    yield env
    env.close()


@pytest.fixture(scope="module")
def kinematic() -> Iterator[WamBottlesEnv]:
    yield from _reset_env("kinematic")


@pytest.fixture(scope="module")
def physics() -> Iterator[WamBottlesEnv]:
    yield from _reset_env("pybullet")


@pytest.fixture(scope="module")
def outcomes(kinematic: WamBottlesEnv, physics: WamBottlesEnv) -> dict[str, tuple[np.ndarray, dict]]:
    """Each backend's (rewards, info) for the named paths, evaluated once."""
    thetas = np.array(list(PATHS.values()))
    return {"kinematic": kinematic.evaluate_batch(thetas), "pybullet": physics.evaluate_batch(thetas)}


def _row(outcome: tuple[np.ndarray, dict], name: str) -> tuple[float, dict]:
    k = list(PATHS).index(name)
    rewards, info = outcome
    return float(rewards[k]), {key: value[k] for key, value in info.items()}


# ---------------------------------------------------------------------------------------------- spaces
def test_spaces(kinematic: WamBottlesEnv) -> None:
    assert kinematic.action_space.shape == (20,)
    assert kinematic.action_space.dtype == np.float32
    space = kinematic.action_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    obs, _ = kinematic.reset(seed=1)
    assert obs.shape == (1,) and kinematic.observation_space.contains(obs)


def test_theta_zero_is_the_straight_line(kinematic: WamBottlesEnv) -> None:
    path = kinematic.paths(np.zeros((1, 20)))[0]
    assert np.max(np.abs(path[:, 1])) == 0.0
    assert path[0, 0] == pytest.approx(0.0) and path[-1, 0] == pytest.approx(kinematic.line_length, abs=2e-3)


# ---------------------------------------------------------------------------------------------- rewards
@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_straight_line_knocks_both_bottles(outcomes: dict, backend: str) -> None:
    reward, info = _row(outcomes[backend], "straight")
    assert info["bottles_down"] == 2 and not info["crossed"] and not info["success"]
    assert info["length"] == pytest.approx(0.7, abs=5e-3)
    assert reward == pytest.approx(-4.0 - 0.15 * info["length"] - 4.0)  # eq. (14): not crossed


def test_straight_line_with_eq13(kinematic: WamBottlesEnv) -> None:
    env = WamBottlesEnv(backend="kinematic", reward="paper13")
    _, reward, terminated, truncated, info = env.step(np.zeros(20))
    assert terminated and not truncated
    assert info["bottles_down"] == 2
    assert reward == pytest.approx(-4.0 - 0.15 * info["length"])


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_s_path_succeeds(outcomes: dict, backend: str) -> None:
    reward, info = _row(outcomes[backend], "s_between")
    assert info["success"] and info["crossed"] and info["bottles_down"] == 0
    assert reward > -1.0
    assert reward == pytest.approx(-0.15 * info["length"])


@pytest.mark.parametrize("name", list(PATHS))
def test_backends_agree_on_clear_paths(outcomes: dict, name: str) -> None:
    reward_k, info_k = _row(outcomes["kinematic"], name)
    reward_p, info_p = _row(outcomes["pybullet"], name)
    np.testing.assert_array_equal(info_k["bottle_down"], EXPECTED_DOWN[name])
    np.testing.assert_array_equal(info_p["bottle_down"], EXPECTED_DOWN[name])
    assert info_k["crossed"] == info_p["crossed"]
    assert reward_k == pytest.approx(reward_p, abs=1e-12)
    assert info_p["tracking_error"] < 5e-3  # the arm really followed the path it was judged on


def test_extreme_parameters_stay_reachable(physics: WamBottlesEnv) -> None:
    """Paths are clipped to the arm's reach in front of it, so even θ at the bounds is followed."""
    bound = float(physics.action_space.high[0])
    thetas = np.zeros((4, 20))
    thetas[0, 10:], thetas[1, 10:], thetas[2, :10], thetas[3, :10] = bound, -bound, bound, -bound
    env = WamBottlesEnv(backend="pybullet", info_paths=True)
    try:
        _, info = env.evaluate_batch(thetas)
    finally:
        env.close()
    radius = np.linalg.norm(info["path"], axis=-1)
    low, high = env.layout.reach
    assert radius.min() >= low - 1e-9 and radius.max() <= high + 1e-9
    assert info["path"][..., 0].min() >= env.layout.front - 1e-9
    assert info["tracking_error"].max() < 0.03  # fast, but followed


def test_one_sided_paths_do_not_cross(outcomes: dict) -> None:
    for name in ("left_of_both", "right_of_both", "hits_first_only"):
        reward, info = _row(outcomes["kinematic"], name)
        assert not info["crossed"] and reward < -4.0
    assert list(_row(outcomes["kinematic"], "left_of_both")[1]["sides"]) == [1.0, 1.0]
    assert list(_row(outcomes["kinematic"], "right_of_both")[1]["sides"]) == [-1.0, -1.0]


def test_initial_policy_explores_every_kind_of_solution(kinematic: WamBottlesEnv) -> None:
    """N(0, I) must already reach the three families of Fig. 10, or the search has nothing to find."""
    thetas = np.random.default_rng(0).normal(size=(2000, 20))
    rewards, info = kinematic.evaluate_batch(thetas)
    one_sided_clean = (~info["crossed"]) & (info["bottles_down"] == 0)
    knocking = info["bottles_down"] > 0
    assert info["success"].mean() > 0.01
    assert one_sided_clean.mean() > 0.1
    assert knocking.mean() > 0.2
    assert np.all(rewards[info["success"]] > -1.0)


# ---------------------------------------------------------------------------------------------- API
@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_gymnasium_and_sb3_checkers_pass(backend: str) -> None:
    assert_passes_env_checkers(WamBottlesEnv(backend=backend, render_mode="rgb_array"))


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_render_shows_the_scene(backend: str) -> None:
    env = WamBottlesEnv(backend=backend, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        before = env.render()
        env.step(PATHS["s_between"])
        after = env.render()
        assert before.shape == after.shape == (400, 320, 3) and after.dtype == np.uint8
        orange = np.all(after == (230, 120, 20), axis=2)
        assert orange.sum() > 100 and not np.all(before == (230, 120, 20), axis=2).any()
    finally:
        env.close()


def test_same_seed_same_rollout_in_pybullet(physics: WamBottlesEnv) -> None:
    """Restored snapshots make a rollout independent of what ran before it, and of the env instance."""
    thetas = np.array([PATHS["hits_first_only"], PATHS["s_between"], PATHS["hits_first_only"]])
    physics.reset(seed=5)
    rewards, info = physics.evaluate_batch(thetas)
    assert rewards[0] == rewards[2] and info["tracking_error"][0] == info["tracking_error"][2]
    other = WamBottlesEnv(backend="pybullet")
    try:
        other.reset(seed=5)
        rewards_again, info_again = other.evaluate_batch(thetas)
        np.testing.assert_array_equal(rewards_again, rewards)
        np.testing.assert_array_equal(info_again["tracking_error"], info["tracking_error"])
        # Alone rather than in a batch, the numbers may differ in the last bits (BLAS kernels differ
        # with the batch shape), never in outcome.
        _, reward_alone, _, _, alone = other.step(thetas[0])
        assert reward_alone == rewards[0]
        assert alone["tracking_error"] == pytest.approx(info["tracking_error"][0], rel=1e-4)
    finally:
        other.close()


@pytest.mark.parametrize(
    "action, message",
    [(np.zeros(19), "shape"), (np.zeros((2, 3)), "shape"), (np.full(20, np.nan), "NaN")],
)
def test_bad_actions_are_refused(kinematic: WamBottlesEnv, action: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        kinematic.step(action)


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="reward"):
        WamBottlesEnv(backend="kinematic", reward="paper15")
    with pytest.raises(ValueError, match="backend"):
        WamBottlesEnv(backend="mujoco")
    with pytest.raises(ValueError, match="physics_time_step"):
        WamBottlesEnv(backend="kinematic", physics_time_step=0.003)


def test_paths_are_returned_on_request() -> None:
    env = WamBottlesEnv(backend="kinematic", info_paths=True)
    _, info = env.evaluate_batch(np.zeros((3, 20)))
    assert info["path"].shape == (3, 201, 2)
    np.testing.assert_allclose(info["path"][0, 0], env.layout.start)


def test_make_step_close_leaves_no_connection_open() -> None:
    def probe_id() -> int:
        client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        client_id = client._client
        client.disconnect()
        return client_id

    first_free = probe_id()
    for _ in range(200):
        env = WamBottlesEnv(backend="pybullet", settle_time=0.0, motion_time=0.2)
        client_id = env._sim.client_id
        env.step(np.zeros(20))
        env.close()
        assert not pybullet.getConnectionInfo(physicsClientId=client_id)["isConnected"]
    assert probe_id() == first_free  # no server slot is still taken


def test_registered_id_makes_the_env() -> None:
    pytest.importorskip("dreps_gym")
    env = gym.make("dreps_gym/WamBottles-v0", backend="kinematic")
    try:
        env.reset(seed=0)
        _, reward, terminated, _, info = env.step(np.zeros(20, dtype=np.float32))
        assert terminated and info["bottles_down"] == 2 and reward < -8.0
    finally:
        env.close()


def test_layout_from_a_config_mapping() -> None:
    env = WamBottlesEnv(backend="kinematic", layout={"bottle_fractions": [0.42, 0.58]})
    np.testing.assert_allclose(env.layout.bottle_positions, [[0.5, -0.056], [0.5, 0.056]], atol=1e-12)
    with pytest.raises(ValueError, match="unknown layout field"):
        WamBottlesEnv(backend="kinematic", layout={"bottle_count": 3})
