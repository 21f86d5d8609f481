"""DREPS: dual gradients against finite differences, the reduction to REPS, the KL guard, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

import dreps_gym.dreps as dreps_module
from dreps_gym import (
    Gaussian,
    cluster_samples,
    dreps_dual,
    dreps_weights,
    reps_dual,
    reps_weights,
    update_policy,
)
from dreps_gym.adaptation import FitRule
from dreps_gym.dreps import KL_TOLERANCE
from dreps_gym.reps import solve_normalised_eta


def dual_inputs(batch, policy):
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=3, n_high=1, selection="fixed")
    log_q = policy.logpdf(thetas)
    log_p = log_q + np.random.default_rng(1).normal(scale=0.2, size=log_q.size)
    log_low = np.column_stack([g.logpdf(thetas) for g in low])
    log_high = np.column_stack([g.logpdf(thetas) for g in high])
    return rewards, log_q, log_p, log_low, log_high


@pytest.mark.parametrize(
    "point", [[3.0, 0.2, 0.1, 0.3, 0.5], [10.0, 1.0, 2.0, 0.5, 0.05], [1.2, 0.0, 0.0, 0.0, 0.0]]
)
def test_dual_gradient_matches_finite_differences(batch, policy, point) -> None:
    inputs = dual_inputs(batch, policy)
    point = np.asarray(point)
    value, gradient = dreps_dual(point, *inputs, 0.5, 5.0, 1.0)
    assert np.isfinite(value)
    step = 1e-6
    numeric = np.array(
        [
            (
                dreps_dual(point + step * e, *inputs, 0.5, 5.0, 1.0)[0]
                - dreps_dual(point - step * e, *inputs, 0.5, 5.0, 1.0)[0]
            )
            / (2 * step)
            for e in np.eye(point.size)
        ]
    )
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-6)


def test_linear_curvature_row_is_a_lower_bound_on_the_exact_margin(batch, policy) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=2, n_high=1, selection="fixed")
    row = dreps_module.curvature_row(policy, low, high)
    precisions = dreps_module.whitened_precisions(policy, [*low, *high])
    signs = np.array([-1.0, -1.0, 1.0])
    rng = np.random.default_rng(0)
    for _ in range(200):
        point = rng.uniform(0.0, 2.0, size=4)
        matrix = point[0] * np.eye(2) + np.tensordot(signs * point[1:], precisions, axes=1)
        exact = np.linalg.eigvalsh(matrix)[0] - dreps_module.CURVATURE_MARGIN * (point[0] + signs @ point[1:])
        assert row @ point <= exact + 1e-9


def test_dual_reduces_to_reps_when_cluster_multipliers_vanish(batch, policy) -> None:
    rewards, log_q, log_p, log_low, log_high = dual_inputs(batch, policy)
    for eta in (0.4, 2.0, 9.0):
        value, gradient = dreps_dual(
            np.array([eta, 0, 0, 0, 0.0]), rewards, log_q, log_p, log_low, log_high, 0.5, 5, 1
        )
        reps_value, reps_gradient = reps_dual(eta, rewards, 0.5, log_q - log_p)
        assert value == pytest.approx(reps_value, rel=1e-12, abs=1e-12)
        assert gradient[0] == pytest.approx(reps_gradient, rel=1e-9, abs=1e-12)


def test_no_clusters_gives_reps_weights_exactly(batch, policy) -> None:
    thetas, rewards = batch
    log_sampling = policy.logpdf(thetas) + 0.1 * np.sin(np.arange(rewards.size))
    weights, info = dreps_weights(thetas, rewards, policy, [], [], 0.5, 5.0, 1.0, 0.1, log_sampling)
    reps, eta = reps_weights(rewards, 0.5, policy.logpdf(thetas) - log_sampling)
    np.testing.assert_allclose(weights, reps, rtol=1e-9, atol=1e-15)
    assert info["eta"] == pytest.approx(eta, rel=1e-9)
    assert info["success"]


def test_solution_satisfies_kkt_conditions(batch, policy) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=2, n_high=1, selection="fixed")
    weights, info = dreps_weights(thetas, rewards, policy, low, high, 0.5, 0.3, 3.0, 0.002)
    assert info["success"], info["message"]
    assert weights.sum() == pytest.approx(1.0)
    assert info["nu"].sum() >= 0.002 * np.ptp(rewards) * (1 - 1e-9)  # ν_min is in units of the reward range
    assert np.all(info["omega"] >= -1e-12)
    assert info["eta"] + info["omega"].sum() - info["nu"].sum() > 0


@pytest.mark.parametrize("dim", [2, 20])
def test_every_update_respects_the_kl_bound_or_names_its_fallback(dim: int) -> None:
    rng = np.random.default_rng(dim)
    policy = Gaussian(np.zeros(dim), np.eye(dim))
    target = rng.normal(size=dim)
    for _ in range(8):
        thetas = policy.sample(50, rng)
        rewards = -np.linalg.norm(thetas - target, axis=1) - 3 * np.exp(-np.sum(thetas**2, axis=1))
        low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=4, n_high=1)
        new_policy, info = update_policy(thetas, rewards, policy, low=low, high=high, nu_min=0.01)
        assert new_policy.kl(policy) == pytest.approx(info["kl"], rel=1e-9, abs=1e-12)
        assert info["kl"] <= 0.5 * (1 + KL_TOLERANCE) + 1e-12
        assert info["guard"] in {"none", "backtrack", "attractors-only", "reps", "interpolate"}
        if info["guard"] == "interpolate":
            assert info["kl_fit"] > 0.5 * (1 + KL_TOLERANCE)
        policy = new_policy


def test_a_failing_solver_falls_back_and_says_so(batch, policy, monkeypatch) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=3, n_high=1, selection="fixed")

    def broken(*args, **kwargs):
        raise ValueError("simulated breakdown")

    monkeypatch.setattr(dreps_module, "minimize", broken)
    monkeypatch.setattr(dreps_module, "minimize_active_set", lambda *a, **k: (a[1], False, "no convergence"))
    new_policy, info = update_policy(thetas, rewards, policy, low=low, high=high, nu_min=0.01)
    assert info["guard"] == "reps"
    assert np.all(np.isfinite(new_policy.mean)) and np.all(np.isfinite(new_policy.cov))
    reps_policy, _ = update_policy(thetas, rewards, policy)
    np.testing.assert_allclose(new_policy.mean, reps_policy.mean, rtol=1e-12)


def test_bad_arguments_name_themselves(batch, policy) -> None:
    thetas, rewards = batch
    with pytest.raises(ValueError, match="epsilon"):
        update_policy(thetas, rewards, policy, epsilon=0.0)
    with pytest.raises(ValueError, match="rewards must have shape"):
        update_policy(thetas, rewards[:-1], policy)
    with pytest.raises(ValueError, match="thetas must have 2 columns"):
        update_policy(thetas[:, :1], rewards, policy)
    with pytest.raises(ValueError, match="nu_min"):
        dreps_weights(thetas, rewards, policy, [], [], 0.5, 5.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="xi"):
        dreps_weights(thetas, rewards, policy, [], [], 0.5, -5.0, 1.0, 0.0)


def _cluster_dual(batch, policy):
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, n_clusters=6, n_low=2, n_high=1, selection="fixed")
    scaled = (rewards - rewards.max()) / np.ptp(rewards)
    dual = dreps_module._build_dual(
        scaled,
        policy.logpdf(thetas),
        policy.logpdf(thetas),
        np.column_stack([g.logpdf(thetas) for g in low]),
        np.column_stack([g.logpdf(thetas) for g in high]),
        0.5,
        0.3,
        3.0,
        dreps_module.curvature_row(policy, low, high),
    )
    return dual, scaled


def test_dual_hessian_matches_finite_differences_of_the_gradient(batch, policy) -> None:
    dual, _ = _cluster_dual(batch, policy)
    point = np.array([2.0, 0.05, 0.1, 0.3])
    step = 1e-6
    numeric = np.column_stack(
        [(dual(point + step * e)[1] - dual(point - step * e)[1]) / (2 * step) for e in np.eye(4)]
    )
    np.testing.assert_allclose(dual.hessian(point), numeric, rtol=1e-5, atol=1e-7)
    assert np.linalg.eigvalsh(dual.hessian(point))[0] >= -1e-12  # convex


def test_active_set_newton_agrees_with_slsqp(batch, policy) -> None:
    dual, scaled = _cluster_dual(batch, policy)
    floor = np.array([0.01, 0.02])
    eta_reps = solve_normalised_eta(scaled, 0.5, np.zeros(scaled.size))
    newton, ok, _ = dreps_module._solve(dual, eta_reps, floor, 1)
    assert ok
    bounds = [(dreps_module.ETA_MIN, 1e4), (0.01, 1e4), (0.02, 1e4), (0.0, 1e4)]
    start = newton * 1.5 + 0.1
    reference, _, _ = dreps_module._solve_slsqp(dual, start, bounds)
    assert dual(newton)[0] <= dual(reference)[0] + 1e-9
    np.testing.assert_allclose(newton, reference, rtol=1e-4, atol=1e-5)


def infeasible_batch() -> tuple[np.ndarray, np.ndarray, Gaussian, list, list]:
    """A 5-D batch of a stepped reward whose repulsor cannot be kept ξ = 5 nats from π within ε = 0.5:
    the dual is unbounded below and its solve runs to the multipliers' box."""
    policy = Gaussian(np.zeros(5), np.eye(5))
    thetas = policy.sample(40, np.random.default_rng(0))
    rewards = -np.floor(2.0 * (thetas**2).sum(1))
    low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    return thetas, rewards, policy, low, high


def test_an_infeasible_dual_stops_at_its_box_with_the_full_solves_verdict(monkeypatch) -> None:
    """The solve stops where a multiplier reaches its box (such a solution is refused as infeasible
    whatever follows) instead of polishing it on the box: same verdict, fewer dual evaluations."""
    thetas, rewards, policy, low, high = infeasible_batch()
    evaluations: list[np.ndarray] = []
    evaluate = dreps_module._Dual.evaluate

    def counted(self, multipliers, with_hessian=True):
        evaluations.append(multipliers)
        return evaluate(self, multipliers, with_hessian)

    monkeypatch.setattr(dreps_module._Dual, "evaluate", counted)
    _, stopped = dreps_weights(thetas, rewards, policy, low, high, 0.5, 5.0, 1.0, 0.002)
    n_stopped = len(evaluations)
    full_solve = dreps_module.minimize_active_set
    monkeypatch.setattr(dreps_module, "minimize_active_set", lambda *a, stop=None, **k: full_solve(*a, **k))
    evaluations.clear()
    _, full = dreps_weights(thetas, rewards, policy, low, high, 0.5, 5.0, 1.0, 0.002)
    assert stopped["message"] == full["message"] and stopped["message"].startswith("infeasible")
    assert not stopped["success"] and not full["success"]
    assert n_stopped < len(evaluations)


def test_a_rung_whose_dual_failed_is_not_fitted(monkeypatch) -> None:
    """The guard never accepts a rung whose dual failed, so it does not fit (nor measure) one."""
    thetas, rewards, policy, low, high = infeasible_batch()
    fitted: list[np.ndarray] = []
    verdicts: list[bool] = []

    class RecordingFit(FitRule):
        def fit(self, thetas: np.ndarray, weights: np.ndarray, policy: Gaussian) -> Gaussian:
            fitted.append(weights)
            return super().fit(thetas, weights, policy)

    batch_weights = dreps_module._batch_weights

    def recorded(*args, **kwargs):
        weights, info = batch_weights(*args, **kwargs)
        verdicts.append(bool(info["success"]))
        return weights, info

    monkeypatch.setattr(dreps_module, "_batch_weights", recorded)
    new, info = update_policy(
        thetas, rewards, policy, low=low, high=high, nu_min=0.002, fit_rule=RecordingFit()
    )
    assert not all(verdicts) and len(fitted) == sum(verdicts) >= 1
    assert info["success"] and new.kl(policy) <= 0.5 * (1.0 + KL_TOLERANCE)
