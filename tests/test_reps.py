"""REPS: the dual's gradient, its optimum, the sample-based KL bound, scale invariance, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from dreps_gym import reps_dual, reps_weights
from dreps_gym.reps import ETA_BOUNDS


def finite_difference(function, x: float, step: float = 1e-6) -> float:
    return (function(x + step) - function(x - step)) / (2 * step)


@pytest.mark.parametrize("eta", [0.3, 1.7, 12.0])
def test_dual_gradient_matches_finite_differences(batch, eta: float) -> None:
    _, rewards = batch
    log_ratio = np.random.default_rng(0).normal(scale=0.3, size=rewards.size)
    _, gradient = reps_dual(eta, rewards, 0.5, log_ratio)
    numeric = finite_difference(lambda e: reps_dual(e, rewards, 0.5, log_ratio)[0], eta)
    assert gradient == pytest.approx(numeric, rel=1e-6, abs=1e-8)


def test_solution_is_the_dual_minimum_and_meets_the_sample_kl_bound(batch) -> None:
    _, rewards = batch
    weights, eta = reps_weights(rewards, 0.5)
    assert weights.sum() == pytest.approx(1.0, abs=1e-12)
    value, gradient = reps_dual(eta, rewards, 0.5)
    assert abs(gradient) < 1e-8
    assert value <= reps_dual(eta * 1.01, rewards, 0.5)[0]
    assert value <= reps_dual(eta * 0.99, rewards, 0.5)[0]
    sample_kl = float(np.sum(weights * np.log(weights * rewards.size)))
    assert sample_kl == pytest.approx(0.5, abs=1e-6)  # the bound is active at the optimum


def test_weights_are_invariant_to_reward_shift_and_scale(batch) -> None:
    _, rewards = batch
    weights, eta = reps_weights(rewards, 0.5)
    for scale, shift in [(1e-8, 3.0), (1e8, -1e9), (7.0, 0.0)]:
        scaled_weights, scaled_eta = reps_weights(scale * rewards + shift, 0.5)
        np.testing.assert_allclose(scaled_weights, weights, rtol=1e-7, atol=1e-12)
        assert scaled_eta == pytest.approx(scale * eta, rel=1e-7)


def test_flat_rewards_give_importance_weights() -> None:
    log_ratio = np.log(np.array([1.0, 2.0, 1.0]))
    weights, eta = reps_weights(np.full(3, -4.0), 0.5, log_ratio)
    np.testing.assert_allclose(weights, [0.25, 0.5, 0.25])
    assert np.isinf(eta)


@pytest.mark.parametrize(
    ("rewards", "epsilon", "log_ratio", "message"),
    [
        (np.array([1.0, np.nan]), 0.5, None, "rewards contain NaN"),
        (np.array([1.0, np.inf]), 0.5, None, "rewards contain NaN"),
        (np.array([1.0, 2.0]), 0.0, None, "epsilon"),
        (np.array([1.0, 2.0]), -1.0, None, "epsilon"),
        (np.array([1.0, 2.0]), 0.5, np.zeros(3), "log_ratio"),
    ],
)
def test_bad_input_names_the_argument(rewards, epsilon, log_ratio, message) -> None:
    with pytest.raises(ValueError, match=message):
        reps_weights(rewards, epsilon, log_ratio)


def test_a_bound_wider_than_log_n_puts_all_weight_on_the_best_sample(batch) -> None:
    """KL(d ‖ uniform) ≤ log N always holds, so ε ≥ log N leaves η at its lower bracket end."""
    _, rewards = batch
    weights, eta = reps_weights(rewards, 1.5 * np.log(rewards.size))
    assert eta == pytest.approx(ETA_BOUNDS[0] * np.ptp(rewards))
    assert weights[np.argmax(rewards)] == pytest.approx(1.0)


def test_importance_ratios_too_small_for_the_bound_leave_the_rewards_without_effect(batch) -> None:
    """If the mean importance ratio is below exp(−ε), dh/dη < 0 for every η: the optimum is η = ∞."""
    _, rewards = batch
    log_ratio = np.full(rewards.size, -3.0)
    weights, eta = reps_weights(rewards, 0.5, log_ratio)
    assert np.isinf(eta)
    np.testing.assert_allclose(weights, np.full(rewards.size, 1.0 / rewards.size))
