"""The diagonal covariance model: every O(D) shortcut against the dense closed form it replaces.

A diagonal policy (``Gaussian.diagonal``) stores its D variances only; its densities, KL, whitening,
interpolation, fits, clusters, dual curvature row, KL guard and step-size scaling all have their own
O(N·D) branch. Each is checked here against the same quantity computed from the dense matrices.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from dreps_gym import Gaussian, cluster_samples, update_policy
from dreps_gym.adaptation import FitRule, diagonal_rate, scale_within_bound
from dreps_gym.dreps import _interpolate_into_bound, _precision_extremes, whitened_precisions


def diagonal_pair(rng: np.random.Generator, dim: int) -> tuple[Gaussian, Gaussian]:
    """A diagonal Gaussian and the same distribution stored as a full one."""
    mean, variances = rng.standard_normal(dim), rng.uniform(0.2, 3.0, dim)
    return Gaussian.diagonal(mean, variances), Gaussian(mean, np.diag(variances))


def test_densities_sampling_and_entropy_match_the_dense_form() -> None:
    rng = np.random.default_rng(0)
    diagonal, dense = diagonal_pair(rng, 7)
    assert diagonal.is_diagonal and not dense.is_diagonal
    points = rng.standard_normal((20, 7))
    reference = multivariate_normal(dense.mean, dense.cov)
    np.testing.assert_allclose(diagonal.logpdf(points), reference.logpdf(points), rtol=1e-12)
    assert diagonal.entropy() == pytest.approx(reference.entropy(), rel=1e-12)
    assert diagonal.log_det == pytest.approx(dense.log_det, rel=1e-12)
    np.testing.assert_allclose(diagonal.cov, dense.cov)
    np.testing.assert_allclose(diagonal.chol, dense.chol)
    np.testing.assert_allclose(diagonal.whiten(points.T), dense.whiten(points.T), rtol=1e-12)
    assert diagonal.largest_std == pytest.approx(dense.largest_std, rel=1e-12)
    samples = diagonal.sample(100_000, rng)
    np.testing.assert_allclose(samples.var(axis=0), diagonal.variances, rtol=0.03)


@pytest.mark.parametrize("dim", [1, 5, 60])
def test_kl_and_trace_match_the_dense_closed_form(dim: int) -> None:
    rng = np.random.default_rng(dim)
    (p, p_dense), (q, q_dense) = diagonal_pair(rng, dim), diagonal_pair(rng, dim)
    assert p.kl(q) == pytest.approx(p_dense.kl(q_dense), rel=1e-10)
    assert p.trace_ratio(q) == pytest.approx(p_dense.trace_ratio(q_dense), rel=1e-12)
    assert p.kl(q_dense) == pytest.approx(p_dense.kl(q_dense), rel=1e-10)  # mixed storage
    assert p.kl(p) == pytest.approx(0.0, abs=1e-12)


def test_interpolation_and_scaling_stay_diagonal_and_exact() -> None:
    rng = np.random.default_rng(1)
    (p, p_dense), (q, q_dense) = diagonal_pair(rng, 6), diagonal_pair(rng, 6)
    half = p.interpolate(q, 0.3)
    assert half.is_diagonal
    np.testing.assert_allclose(half.cov, p_dense.interpolate(q_dense, 0.3).cov, rtol=1e-12)
    scaled = p.scaled(2.5)
    assert scaled.is_diagonal
    np.testing.assert_allclose(scaled.variances, 2.5 * p.variances)


def test_bad_variances_are_refused() -> None:
    with pytest.raises(ValueError, match="variances"):
        Gaussian.diagonal(np.zeros(2), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="variances"):
        Gaussian.diagonal(np.zeros(2), np.array([1.0, np.inf]))
    with pytest.raises(ValueError, match="variances"):
        Gaussian.diagonal(np.zeros(2), np.ones(3))


def test_diagonal_fit_is_the_dense_fits_diagonal_at_sep_cma_rate() -> None:
    rng = np.random.default_rng(2)
    policy, _ = diagonal_pair(rng, 8)
    thetas = policy.sample(40, rng)
    weights = rng.random(40)
    weights /= weights.sum()
    n_eff = 1.0 / float(weights @ weights)
    mean = weights @ thetas
    wmle = weights @ (thetas - mean) ** 2
    paper = FitRule().fit(thetas, weights, policy)
    assert paper.is_diagonal
    np.testing.assert_allclose(paper.variances, wmle, rtol=1e-12)
    improved = FitRule(rate="ess").fit(thetas, weights, policy)
    rate = diagonal_rate(n_eff, 8)
    np.testing.assert_allclose(improved.variances, rate * wmle + (1 - rate) * policy.variances, rtol=1e-12)
    np.testing.assert_allclose(improved.mean, mean, rtol=1e-12)


def test_diagonal_rate_grows_as_the_model_shrinks() -> None:
    from dreps_gym.adaptation import covariance_rate

    for dim in (10, 84, 300):
        assert diagonal_rate(20.0, dim) > (dim + 2) / 6 * covariance_rate(20.0, dim)
    assert diagonal_rate(1.0, 10) == 0.0 and diagonal_rate(1e9, 10) == 1.0


def test_guard_interpolation_matches_the_dense_guard() -> None:
    rng = np.random.default_rng(3)
    (old, old_dense), (new, new_dense) = diagonal_pair(rng, 30), diagonal_pair(rng, 30)
    step, t_cov, kl = _interpolate_into_bound(old, new, 0.5)
    step_dense, t_dense, kl_dense = _interpolate_into_bound(old_dense, new_dense, 0.5)
    assert step.is_diagonal
    assert t_cov == pytest.approx(t_dense, rel=1e-9) and kl == pytest.approx(kl_dense, rel=1e-9)
    assert kl <= 0.5
    np.testing.assert_allclose(step.cov, step_dense.cov, rtol=1e-9)


@pytest.mark.parametrize("log_factor", [-3.0, -0.2, 0.4, 5.0])
def test_step_size_scaling_matches_the_dense_form(log_factor: float) -> None:
    rng = np.random.default_rng(4)
    (old, old_dense), (new, new_dense) = diagonal_pair(rng, 12), diagonal_pair(rng, 12)
    new = old.interpolate(new, 0.05)
    new_dense = old_dense.interpolate(new_dense, 0.05)
    scaled, factor, kl = scale_within_bound(old, new, log_factor, 0.55)
    scaled_dense, factor_dense, kl_dense = scale_within_bound(old_dense, new_dense, log_factor, 0.55)
    assert scaled.is_diagonal and kl <= 0.55
    np.testing.assert_allclose(scaled.cov, scaled_dense.cov, rtol=1e-9)
    assert factor == pytest.approx(factor_dense, rel=1e-9) and kl == pytest.approx(kl_dense, rel=1e-9)


def test_clusters_and_curvature_row_match_the_dense_form() -> None:
    rng = np.random.default_rng(5)
    policy, dense = diagonal_pair(rng, 5)
    thetas = policy.sample(60, rng)
    rewards = -np.sum((thetas - 1.0) ** 2, axis=1)
    low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1, low_shrinkage=0.3)
    low_dense, high_dense = cluster_samples(thetas, rewards, dense, 6, 4, 1, low_shrinkage=0.3)
    assert len(low) == len(low_dense) and len(high) == len(high_dense)
    for cluster, reference in zip([*low, *high], [*low_dense, *high_dense], strict=True):
        assert cluster.is_diagonal
        np.testing.assert_allclose(cluster.mean, reference.mean, rtol=1e-12)
        np.testing.assert_allclose(cluster.variances, np.diag(reference.cov), rtol=1e-9)
        eigenvalues = np.linalg.eigvalsh(whitened_precisions(dense, [cluster])[0])
        np.testing.assert_allclose(_precision_extremes(policy, cluster), eigenvalues[[0, -1]], rtol=1e-9)
    shared = cluster_samples(thetas, rewards, policy, 6, 4, 0, selection="fixed")[0]
    assert shared
    assert all(cluster.variances is policy.variances for cluster in shared)
    np.testing.assert_array_equal(_precision_extremes(policy, shared[0]), [1.0, 1.0])


@pytest.mark.parametrize("clusters", [False, True])
def test_update_keeps_the_model_diagonal_and_the_kl_bound(clusters: bool) -> None:
    rng = np.random.default_rng(6)
    policy = Gaussian.diagonal(np.zeros(40), np.ones(40))
    for _ in range(15):
        thetas = policy.sample(30, rng)
        rewards = -np.sum((thetas - 2.0) ** 2, axis=1)
        low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1) if clusters else ([], [])
        new, info = update_policy(
            thetas, rewards, policy, low=low, high=high, nu_min=0.002, fit_rule=FitRule(rate="ess")
        )
        assert new.is_diagonal
        dense_kl = Gaussian(new.mean, new.cov).kl(Gaussian(policy.mean, policy.cov))
        assert info["kl"] == pytest.approx(dense_kl, rel=1e-9) and dense_kl <= 0.5 * 1.1
        policy = new
