"""Regression tests of the core's reliability: each reproducer of the core's failures, now fixed.

Item 2 (the KL bound over long runs) is in ``test_core_long_runs.py``; the randomised sweep in
``test_properties.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dreps_gym import Gaussian, cluster_samples, reps_weights, update_policy
from dreps_gym.active_set import NON_FINITE, STOPPED, _WorkingSystem, minimize_active_set
from dreps_gym.clustering import MIN_SHRINKAGE
from dreps_gym.dreps import _interpolate_into_bound, dreps_weights
from dreps_gym.numerics import symmetric_eigenvalues
from trainers.strategies import make_strategy

ROOT = Path(__file__).resolve().parents[1]
EPSILON = 0.5


def closed_form_kl(new: Gaussian, old: Gaussian) -> float:
    """KL(new ‖ old) from numpy's inverse and log-determinants, independent of Gaussian.kl."""
    inverse = np.linalg.inv(old.cov)
    shift = old.mean - new.mean
    log_ratio = np.linalg.slogdet(old.cov)[1] - np.linalg.slogdet(new.cov)[1]
    return 0.5 * (np.trace(inverse @ new.cov) + shift @ inverse @ shift - new.dim + log_ratio)


def assert_sound(strategy, old: Gaussian, bound: float) -> None:
    """The policy is finite and PD, and its KL from ``old`` (recomputed) is within ``bound``."""
    assert np.isfinite(strategy.mean).all() and np.isfinite(strategy.cov).all()
    assert np.linalg.eigvalsh(strategy.cov)[0] > 0.0
    assert closed_form_kl(strategy.policy, old) <= bound * (1.0 + 1e-9)


# ------------------------------------------------------------------------------------------ item 1
HANG_REPRODUCER = """
import numpy as np
from trainers.strategies import make_strategy
s = make_strategy("dreps", np.zeros(3), np.eye(3), seed=0)
th = s.ask(30)
th[0] = 1e100
info = s.tell(th, -np.abs(th).sum(1).clip(-1e6))
assert np.linalg.eigvalsh(s.cov)[0] > 0 and np.isfinite(s.mean).all()
print("guard", info["guard"])
"""


def test_huge_row_does_not_hang_dreps_tell() -> None:
    """The hang reproducer verbatim, in a subprocess with a timeout: a regression fails instead of hanging."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(HANG_REPRODUCER)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert "guard" in done.stdout


def test_non_finite_hessian_stops_the_active_set_before_lapack() -> None:
    def overflowing(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        return float(x @ x), 2.0 * x, np.full((x.size, x.size), np.inf)

    point, converged, message = minimize_active_set(overflowing, np.ones(2), np.eye(2), np.zeros(2))
    assert not converged and message == NON_FINITE
    np.testing.assert_array_equal(point, np.ones(2))


def test_the_active_set_stops_at_the_first_point_its_callers_test_accepts() -> None:
    def smooth(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        return float(np.exp(x).sum() - 3.0 * x.sum()), np.exp(x) - 3.0, np.diag(np.exp(x))

    def past_one(x: np.ndarray) -> bool:
        return bool(x[0] > 1.0)

    start, rows, bounds = np.zeros(2), np.eye(2), np.full(2, -5.0)
    point, converged, message = minimize_active_set(smooth, start, rows, bounds, stop=past_one)
    assert not converged and message == STOPPED and past_one(point)
    optimum, converged, message = minimize_active_set(smooth, start, rows, bounds)
    assert converged and message == "converged"
    np.testing.assert_allclose(optimum, np.log(3.0), rtol=1e-9)


def test_a_working_system_ridges_the_hessian_once_per_step() -> None:
    """The KKT blocks of a working set are built once; each step writes H plus a ridge of 1e-12 of its
    trace, which must not pile up over the steps (along a flat direction the ridge is the step)."""
    hessian, gradient = np.diag([1.0, 0.0, 2.0]), np.array([0.5, 1.0, -1.0])
    rows = np.array([[0.0, 0.0, 1.0]])
    system = _WorkingSystem(3, rows)
    ridge = 1e-12 * 3.0
    kkt = np.block([[hessian + ridge * np.eye(3), -rows.T], [rows, np.zeros((1, 1))]])
    expected = np.linalg.solve(kkt, np.concatenate([-gradient, [0.0]]))
    for _ in range(3):
        step, multipliers = system.step(hessian, gradient)
        np.testing.assert_allclose(np.concatenate([step, multipliers]), expected, rtol=1e-12)
    np.testing.assert_array_equal(hessian, np.diag([1.0, 0.0, 2.0]))


def test_dual_overflow_falls_back_to_reps_weights_and_says_so() -> None:
    policy = Gaussian(np.zeros(3), np.eye(3))
    rng = np.random.default_rng(0)
    thetas = policy.sample(30, rng)
    thetas[0] = 1e100
    rewards = -np.abs(thetas).sum(1).clip(-1e6)
    low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    weights, info = dreps_weights(thetas, rewards, policy, low, high, EPSILON, 5.0, 1.0, 0.002)
    assert not info["success"] and NON_FINITE in info["message"]
    np.testing.assert_allclose(weights, reps_weights(rewards, EPSILON)[0])


@pytest.mark.parametrize("bad", [np.inf, np.nan])
def test_iterative_lapack_wrappers_refuse_non_finite_input(bad: float) -> None:
    matrix = np.eye(3)
    matrix[0, 1] = matrix[1, 0] = bad
    with pytest.raises(ValueError, match="not finite"):
        symmetric_eigenvalues(matrix)


# ------------------------------------------------------------------------------------------ item 3
def test_low_shrinkage_zero_works_with_tiny_repulsive_clusters() -> None:
    """D = 15, so most repulsive clusters have ≤ D members and a singular sample covariance."""
    dim = 15
    strategy = make_strategy("dreps", np.zeros(dim), np.eye(dim), seed=0, low_shrinkage=0.0, n_reuse=0)
    tiny_clusters = 0
    for _ in range(8):
        old = strategy.policy
        thetas = strategy.ask(30)
        rewards = -np.linalg.norm(thetas - 1.0, axis=1)
        low, _ = cluster_samples(thetas, rewards, old, 6, 4, 1, low_shrinkage=0.0)
        for cluster in low:
            tiny_clusters += cluster.members.size <= dim
            whitened = np.linalg.solve(old.chol, np.linalg.solve(old.chol, cluster.cov).T)
            assert np.linalg.eigvalsh(whitened)[0] >= 0.99 * MIN_SHRINKAGE
        strategy.tell(thetas, rewards)
        assert_sound(strategy, old, EPSILON * 1.1)
    assert tiny_clusters > 0


@pytest.mark.parametrize("shrinkage", [0.0, 1e-6, 0.5, 1.0, None])
def test_every_documented_low_shrinkage_value_updates(shrinkage: float | None) -> None:
    strategy = make_strategy("dreps", np.zeros(6), np.eye(6), seed=1, low_shrinkage=shrinkage)
    for _ in range(3):
        old = strategy.policy
        thetas = strategy.ask(12)
        strategy.tell(thetas, -np.linalg.norm(thetas, axis=1))
        assert_sound(strategy, old, EPSILON * 1.1)


# ------------------------------------------------------------------------------------------ item 4
@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
@pytest.mark.parametrize("exponent", [15, 30, 75, 150])
def test_outlier_rows_at_any_representable_scale(name: str, exponent: int) -> None:
    """One row at 10^exponent; DREPS' WMLE used to fail from 1e15 (absolute eigenvalue floor)."""
    strategy = make_strategy(name, np.zeros(3), np.eye(3), seed=0)
    old = strategy.policy
    thetas = strategy.ask(30)
    thetas[0] = 10.0**exponent
    info = strategy.tell(thetas, -np.abs(thetas).sum(1).clip(-1e6))
    assert_sound(strategy, old, EPSILON * 1.1)
    assert info["kl"] <= EPSILON * 1.1


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_rows_beyond_float64_are_refused_naming_thetas(name: str) -> None:
    strategy = make_strategy(name, np.zeros(3), np.eye(3), seed=0)
    thetas = strategy.ask(30)
    thetas[0] = 1e160  # its squared Mahalanobis distance, 1e320, overflows
    with pytest.raises(ValueError, match="thetas"):
        strategy.tell(thetas, -np.ones(30))


def test_fit_floor_is_relative_to_the_largest_eigenvalue() -> None:
    points = np.random.default_rng(2).normal(size=(10, 3))
    points[0] = 1e40
    fitted = Gaussian.fit(points, np.r_[1e-30, np.ones(9)], min_eig=1e-12)
    eigenvalues = np.linalg.eigvalsh(fitted.cov)
    assert eigenvalues[0] > 0.0 and eigenvalues[-1] / eigenvalues[0] <= 1.01e10


# ------------------------------------------------------------------------------------------ item 5
def test_reward_range_beyond_float64_gives_exact_weights() -> None:
    """The weights are scale-free (the dual is homogeneous), so 1.7e308 changes nothing."""
    weights, eta = reps_weights([1.7e308, -1.7e308, 0.0], EPSILON)
    reference, reference_eta = reps_weights([1.0, -1.0, 0.0], EPSILON)
    np.testing.assert_allclose(weights, reference, rtol=1e-12)
    assert np.isfinite(reference_eta) and eta == np.inf  # η in reward units exceeds float64


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_strategies_learn_from_rewards_spanning_float64(name: str) -> None:
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=3)
    for _ in range(3):
        old = strategy.policy
        thetas = strategy.ask(20)
        rewards = np.where(thetas[:, 0] > 0.0, 1.7e308, -1.7e308) * np.abs(thetas[:, 1]).clip(0.1, 1.0)
        info = strategy.tell(thetas, rewards)
        assert_sound(strategy, old, EPSILON * 1.1)
        assert np.isfinite(info["weights"]).all()
    assert strategy.mean[0] > 0.0


# ------------------------------------------------------------------------------------------ item 6
@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_zero_kl_tolerance_lands_on_or_under_the_bound(name: str) -> None:
    """Few samples for the dimension, so most updates interpolate."""
    strategy = make_strategy(name, np.zeros(8), np.eye(8), seed=4, kl_tolerance=0.0)
    for _ in range(25):
        old = strategy.policy
        thetas = strategy.ask(6)
        info = strategy.tell(thetas, -np.linalg.norm(thetas - 2.0, axis=1))
        assert info["kl"] <= EPSILON
        assert closed_form_kl(strategy.policy, old) <= EPSILON * (1.0 + 1e-12)


def test_interpolation_never_overshoots() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        dim = int(rng.integers(1, 12))
        old = Gaussian(rng.normal(size=dim), np.diag(rng.uniform(0.1, 2.0, dim)))
        basis = rng.normal(size=(dim, dim))
        new = Gaussian(rng.normal(scale=5.0, size=dim), basis @ basis.T + 1e-3 * np.eye(dim))
        bound = float(rng.uniform(1e-3, 2.0))
        step, _, kl = _interpolate_into_bound(old, new, bound)
        assert step.kl(old) == kl <= bound


# ------------------------------------------------------------------------------------------ item 7
def _policy() -> Gaussian:
    return Gaussian(np.zeros(2), np.eye(2))


_BATCH = (np.zeros((5, 2)), np.arange(5.0))


def _weights(low: object = (), high: object = (), nu_min: object = 0.0) -> object:
    return dreps_weights(*_BATCH, _policy(), low, high, 0.5, 5.0, 1.0, nu_min)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: make_strategy("reps", np.zeros(2), np.eye(2), epsilon="abc"), "epsilon"),
        (lambda: make_strategy("dreps", np.zeros(2), np.eye(2), epsilon=None), "epsilon"),
        (lambda: make_strategy("reps", np.zeros(2), np.eye(2), seed=-1), "seed"),
        (lambda: make_strategy("reps", np.zeros(2), np.eye(2), seed="x"), "seed"),
        (lambda: make_strategy("random", np.zeros(2), np.eye(2), seed=1.5), "seed"),
        (lambda: make_strategy("dreps", np.zeros(2), np.eye(2), nu_min=[0.1, 0.2]), "nu_min"),
        (lambda: make_strategy("ndreps", np.zeros(2), np.eye(2), max_backtracks=2.5), "max_backtracks"),
        (lambda: make_strategy("dreps", np.zeros(2), np.eye(2), low_shrinkage="half"), "low_shrinkage"),
        (lambda: make_strategy("dreps", np.zeros(2), np.eye(2), xi=None), "xi"),
        (lambda: _policy().logpdf(np.zeros(3)), "X"),
        (lambda: _policy().logpdf(np.zeros((4, 3))), "X"),
        (lambda: _policy().sample(-1, np.random.default_rng(0)), "n"),
        (lambda: _policy().sample(2.5, np.random.default_rng(0)), "n"),
        (lambda: _policy().interpolate(_policy(), np.nan), "fraction"),
        (lambda: _policy().interpolate(_policy(), 1.5), "fraction"),
        (lambda: _weights(low=[Gaussian(np.zeros(3), np.eye(3))]), "low"),
        (lambda: _weights(high=[np.eye(2)]), "high"),
        (lambda: _weights(low=None), "low"),
        (lambda: _weights(nu_min=["a"]), "nu_min"),
        (lambda: update_policy(*_BATCH, _policy(), max_backtracks=2.5), "max_backtracks"),
        (lambda: update_policy(*_BATCH, _policy(), epsilon="abc"), "epsilon"),
        (lambda: reps_weights([0.0, 1.0], None), "epsilon"),
    ],
)
def test_bad_arguments_are_named(call, name: str) -> None:
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        call()


# ------------------------------------------------------------------------------------------ bounded work
def test_the_active_set_solver_stops_at_its_evaluation_budget() -> None:
    """Newton on Σx⁴ from far away converges only linearly: without a budget it would spend its 100
    iterations; it stops after MAX_EVALUATIONS objective calls instead, saying so."""
    from dreps_gym.active_set import EVALUATION_LIMIT, MAX_EVALUATIONS

    calls = []

    def quartic(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        calls.append(1)
        return float(np.sum(x**4)), 4.0 * x**3, np.diag(12.0 * x**2)

    _, converged, message = minimize_active_set(quartic, np.full(2, 1e30), np.eye(2), np.full(2, -1e31))
    assert not converged and message == EVALUATION_LIMIT and len(calls) == MAX_EVALUATIONS


def test_one_reward_row_at_1e150_costs_a_bounded_tell() -> None:
    """One reward of 1e150 among rewards of order 1 made a DREPS tell 50-5,000x slower (a thousand
    line searches); now each dual solve stops at its budget and the rung falls back to REPS' weights.
    ``benchmarks/bench_outlier_tell.py`` measures the ratio (within 10x); here a generous bound."""
    import copy
    import time

    def reward(thetas: np.ndarray) -> np.ndarray:
        return -np.abs(thetas - 1.0).sum(axis=1)

    strategy = make_strategy("dreps", np.zeros(2), np.eye(2), seed=18)
    for _ in range(5):
        thetas = strategy.ask(2)
        strategy.tell(thetas, reward(thetas))
    thetas = strategy.ask(2)
    rewards = reward(thetas)
    spiked = rewards.copy()
    spiked[np.argmin(rewards)] = 1e150

    def seconds(values: np.ndarray) -> float:
        fresh = copy.deepcopy(strategy)
        start = time.perf_counter()
        fresh.tell(thetas, values)
        assert_sound(fresh, strategy.policy, EPSILON * 1.1)
        return time.perf_counter() - start

    usual = float(np.median([seconds(rewards) for _ in range(9)]))
    outlier = min(seconds(spiked) for _ in range(3))
    assert outlier < 30 * usual + 0.02, (usual, outlier)
