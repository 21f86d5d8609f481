"""The KL bound, positive definiteness and conditioning over 2,000 consecutive updates.

Long runs shrink the covariance until, without the mean-resolution floor
(:func:`dreps_gym.gaussian.resolution_floor`), its standard deviations fall below the float spacing
of the mean and every representable move of the mean breaks the bound. Every update's KL is recomputed
here from the returned policies in closed form (numpy's inverse and log-determinants, not
``Gaussian.kl``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from envs.multimodal import default_optima, multimodal_reward
from trainers.strategies import make_strategy

UPDATES = 2000
N = 12
EPSILON = 0.5
TOLERANCE = 0.1
MAX_CONDITION = 1e12


def rastrigin(thetas: np.ndarray) -> np.ndarray:
    return -(10.0 * thetas.shape[1] + (thetas**2 - 10.0 * np.cos(2.0 * np.pi * thetas)).sum(axis=1))


def rosenbrock(thetas: np.ndarray) -> np.ndarray:
    head, tail = thetas[:, :-1], thetas[:, 1:]
    return -(100.0 * (tail - head**2) ** 2 + (1.0 - head) ** 2).sum(axis=1)


def multimodal(thetas: np.ndarray) -> np.ndarray:
    return multimodal_reward(thetas, default_optima(2))


TASKS: dict[str, tuple[int, Callable[[np.ndarray], np.ndarray]]] = {
    "multimodal2d": (2, multimodal),
    "rastrigin10d": (10, rastrigin),
    "rosenbrock10d": (10, rosenbrock),
}


def closed_form_kl(new_mean, new_cov, old_mean, old_cov) -> float:
    inverse = np.linalg.inv(old_cov)
    shift = old_mean - new_mean
    log_ratio = np.linalg.slogdet(old_cov)[1] - np.linalg.slogdet(new_cov)[1]
    return 0.5 * (np.trace(inverse @ new_cov) + shift @ inverse @ shift - new_mean.size + log_ratio)


@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_bound_holds_for_2000_updates(name: str, task: str) -> None:
    dim, reward = TASKS[task]
    strategy = make_strategy(name, np.zeros(dim), np.eye(dim), seed=0, n_reuse=4 * N)
    bound = EPSILON * (1.0 + TOLERANCE)
    worst_kl, worst_condition = 0.0, 0.0
    for _ in range(UPDATES):
        old_mean, old_cov = strategy.mean, strategy.cov
        thetas = strategy.ask(N)
        info = strategy.tell(thetas, reward(thetas))
        eigenvalues = np.linalg.eigvalsh(strategy.cov)
        assert eigenvalues[0] > 0.0
        worst_condition = max(worst_condition, eigenvalues[-1] / eigenvalues[0])
        worst_kl = max(worst_kl, closed_form_kl(strategy.mean, strategy.cov, old_mean, old_cov))
        assert info["kl"] <= bound
    assert worst_kl <= bound * (1.0 + 1e-9), f"KL {worst_kl} > {bound}"
    assert worst_condition <= MAX_CONDITION
    # the run did converge far: the regime where the float resolution of the mean matters
    assert np.sqrt(np.linalg.eigvalsh(strategy.cov)[0]) < 1e-6 * max(1.0, np.abs(strategy.mean).max())
