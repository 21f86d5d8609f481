"""Baselines: CMA-ES and random search under the ask/tell interface, SB3 agents on the same env ids."""

from __future__ import annotations

import numpy as np
import pytest

from envs.multimodal import MultimodalEnv
from trainers.experiments.baselines import SB3_AGENTS, check_agent_params, train_agent
from trainers.strategies import make_strategy

INITIAL_REWARD = -22.5  # eq. (12) at the initial mean θ = 0


def run_strategy(name: str, seed: int, updates: int = 8, n: int = 40) -> tuple[float, object]:
    env = MultimodalEnv()
    params = {"popsize": n} if name == "cmaes" else {}  # CMA-ES fixes its batch: ask for n
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=seed, **params)
    for _ in range(updates):
        thetas = strategy.ask(n)
        rewards, _ = env.evaluate_batch(thetas)
        info = strategy.tell(thetas, rewards)
        assert info["kl"] >= 0.0 and np.isfinite(info["entropy"])
    return float(env.evaluate_batch(strategy.mean)[0][0]), strategy


@pytest.mark.parametrize("name", ["cmaes", "random"])
def test_strategy_baselines_improve_on_the_initial_policy_and_are_deterministic(name: str) -> None:
    final, _ = run_strategy(name, seed=0)
    again, _ = run_strategy(name, seed=0)
    assert final > INITIAL_REWARD + 5.0
    assert final == again


def test_cmaes_state_round_trip_resumes_exactly() -> None:
    env = MultimodalEnv()
    original = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=1, popsize=20)
    for _ in range(3):
        thetas = original.ask(20)
        original.tell(thetas, env.evaluate_batch(thetas)[0])
    clone = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=7, popsize=20)
    clone.set_state(*original.get_state())
    for strategy in (original, clone):
        for _ in range(3):
            thetas = strategy.ask(20)
            strategy.tell(thetas, env.evaluate_batch(thetas)[0])
    np.testing.assert_array_equal(original.mean, clone.mean)


def test_cmaes_refuses_tell_without_ask_and_a_changed_population() -> None:
    strategy = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0, popsize=10)
    with pytest.raises(ValueError, match="ask"):
        strategy.tell(np.zeros((4, 2)), np.zeros(4))
    strategy.ask(10)
    with pytest.raises(ValueError, match="populations of 10"):
        strategy.ask(12)


@pytest.mark.parametrize("name", sorted(SB3_AGENTS))
def test_sb3_agents_train_on_the_registered_env_and_improve(name: str) -> None:
    curve = train_agent(
        name,
        "dreps_gym/Multimodal2D-v0",
        {},
        n_rollouts=50,
        updates=8,
        seed=0,
        tensorboard_log=None,
        params={},
    )
    assert [rollouts for rollouts, _ in curve] == [50 * k for k in range(9)]
    assert curve[-1][1] > curve[0][1]  # better than its own initial policy


def test_unknown_sb3_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="learning_rat"):
        check_agent_params("ppo", {"learning_rat": 1e-3})
