"""Gaussian: densities against scipy, closed-form KL against Monte Carlo, WMLE, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from dreps_gym import Gaussian
from dreps_gym.gaussian import DEFAULT_EIG_FLOOR, floor_eigenvalues


def random_gaussian(rng: np.random.Generator, dim: int) -> Gaussian:
    factor = rng.standard_normal((dim, dim))
    return Gaussian(rng.standard_normal(dim), factor @ factor.T + 0.5 * np.eye(dim))


def test_logpdf_and_entropy_match_scipy() -> None:
    rng = np.random.default_rng(1)
    g = random_gaussian(rng, 4)
    points = rng.standard_normal((10, 4))
    reference = multivariate_normal(g.mean, g.cov)
    np.testing.assert_allclose(g.logpdf(points), reference.logpdf(points), rtol=1e-12)
    assert g.logpdf(points[0]) == pytest.approx(reference.logpdf(points[0]), rel=1e-12)
    assert g.entropy() == pytest.approx(reference.entropy(), rel=1e-12)


def test_kl_closed_form_matches_monte_carlo_and_is_zero_on_itself() -> None:
    rng = np.random.default_rng(2)
    p, q = random_gaussian(rng, 3), random_gaussian(rng, 3)
    samples = p.sample(400_000, rng)
    monte_carlo = float(np.mean(p.logpdf(samples) - q.logpdf(samples)))
    assert p.kl(q) == pytest.approx(monte_carlo, rel=2e-2)
    assert p.kl(p) == pytest.approx(0.0, abs=1e-12)


def test_weighted_fit_recovers_moments_and_stays_positive_definite() -> None:
    rng = np.random.default_rng(3)
    points = rng.standard_normal((50, 3))
    weights = rng.random(50)
    fitted = Gaussian.fit(points, weights)
    w = weights / weights.sum()
    mean = w @ points
    np.testing.assert_allclose(fitted.mean, mean, atol=1e-12)
    np.testing.assert_allclose(fitted.cov, ((points - mean) * w[:, None]).T @ (points - mean), atol=1e-12)
    degenerate = Gaussian.fit(points[:2], min_eig=1e-9)  # two points in 3-D: rank one
    assert np.linalg.eigvalsh(degenerate.cov)[0] == pytest.approx(1e-9, rel=1e-6)


def test_sampling_moments() -> None:
    rng = np.random.default_rng(4)
    g = random_gaussian(rng, 2)
    samples = g.sample(200_000, rng)
    np.testing.assert_allclose(samples.mean(axis=0), g.mean, atol=0.03)
    np.testing.assert_allclose(np.cov(samples, rowvar=False), g.cov, rtol=0.03, atol=0.03)


@pytest.mark.parametrize(
    ("mean", "cov", "message"),
    [
        (np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
        (np.zeros(2), np.eye(3), "cov must have shape"),
        (np.array([0.0, np.nan]), np.eye(2), "mean contains NaN"),
        (np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.zeros(2), np.array([[np.inf, 0.0], [0.0, 1.0]]), "cov contains NaN"),
    ],
)
def test_bad_parameters_are_refused(mean: np.ndarray, cov: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Gaussian(mean, cov)


def test_interpolation_reaches_both_ends() -> None:
    rng = np.random.default_rng(5)
    a, b = random_gaussian(rng, 2), random_gaussian(rng, 2)
    np.testing.assert_allclose(a.interpolate(b, 0.0).cov, a.cov)
    np.testing.assert_allclose(a.interpolate(b, 1.0).mean, b.mean)


def test_eigenvalue_floor_applies_only_where_needed() -> None:
    rng = np.random.default_rng(3)
    basis, _ = np.linalg.qr(rng.standard_normal((4, 4)))
    cov = (basis * np.array([1e-14, 1e-3, 1.0, 2.0])) @ basis.T
    floored = floor_eigenvalues(cov, 1e-6)
    np.testing.assert_allclose(np.linalg.eigvalsh(floored), [1e-6, 1e-3, 1.0, 2.0], rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(floor_eigenvalues(floored, 1e-7), 0.5 * (floored + floored.T))
    relative = np.linalg.eigvalsh(floor_eigenvalues(cov))
    assert relative[0] == pytest.approx(DEFAULT_EIG_FLOOR * 2.0, rel=1e-6)
