"""Batched numpy test functions for fixed-target benchmarks, as rewards to maximise.

Each :class:`TestFunction` maps a ``(n, D)`` batch of parameter vectors to ``(n,)`` rewards and knows its
global optimum (location and reward), which is what fixed-target precisions are measured against. The
classic ones (sphere, the separable ellipsoid, Rastrigin, Rosenbrock, Schwefel, Ackley) are the negated
textbook costs, so their optimum reward is 0. The Gaussian mixture has one global and several local
peaks; its optimum is found numerically (the neighbouring peaks shift it slightly off the global peak's
centre).

Schwefel is rescaled by 100 (``x = 100 θ``) so that its domain [-500, 500] becomes [-5, 5] and the same
initial distributions fit every function here; its optimum is at θ_i = 4.2097.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from dreps_gym.limits import MAX_DIM, MAX_OPTIMA
from dreps_gym.validation import check_count

#: Location of Schwefel's optimum per coordinate, in the rescaled units (x = 100 θ).
SCHWEFEL_OPTIMUM = 4.20968746
SCHWEFEL_SCALE = 100.0
SCHWEFEL_CONSTANT = 418.982887272433


@dataclass(frozen=True)
class TestFunction:
    """A batched reward ``f(thetas) -> (n,)`` with its known global optimum."""

    name: str
    dim: int
    reward: Callable[[np.ndarray], np.ndarray]
    optimum: np.ndarray
    optimum_reward: float

    def __call__(self, thetas: np.ndarray) -> np.ndarray:
        return self.reward(_as_batch(thetas, self.dim))


def _as_batch(thetas: np.ndarray, dim: int) -> np.ndarray:
    batch = np.atleast_2d(np.asarray(thetas, dtype=np.float64))
    if batch.ndim != 2 or batch.shape[1] != dim:
        raise ValueError(f"thetas must have shape (n, {dim}), got {np.shape(thetas)}")
    return batch


# ---------------------------------------------------------------------------------------------- costs
def sphere_reward(thetas: np.ndarray) -> np.ndarray:
    return -np.sum(thetas**2, axis=1)


#: Condition number of the ellipsoid: its axis scales run from 1 to 10³ (coefficients 1 … 10⁶).
ELLIPSOID_CONDITION = 1e6


def ellipsoid_reward(thetas: np.ndarray) -> np.ndarray:
    """The separable ellipsoid ``−Σ 10^{6(i−1)/(D−1)} θ_i²`` (condition 10⁶; the sphere in 1-D)."""
    dim = thetas.shape[1]
    exponents = np.arange(dim) / max(dim - 1, 1)
    return -np.sum(ELLIPSOID_CONDITION**exponents * thetas**2, axis=1)


def rastrigin_reward(thetas: np.ndarray) -> np.ndarray:
    return -(10.0 * thetas.shape[1] + np.sum(thetas**2 - 10.0 * np.cos(2.0 * np.pi * thetas), axis=1))


def rosenbrock_reward(thetas: np.ndarray) -> np.ndarray:
    head, tail = thetas[:, :-1], thetas[:, 1:]
    return -np.sum(100.0 * (tail - head**2) ** 2 + (1.0 - head) ** 2, axis=1)


def schwefel_reward(thetas: np.ndarray) -> np.ndarray:
    x = SCHWEFEL_SCALE * thetas
    return -(SCHWEFEL_CONSTANT * thetas.shape[1] - np.sum(x * np.sin(np.sqrt(np.abs(x))), axis=1))


def ackley_reward(thetas: np.ndarray) -> np.ndarray:
    dim = thetas.shape[1]
    root_mean_square = np.sqrt(np.sum(thetas**2, axis=1) / dim)
    mean_cos = np.sum(np.cos(2.0 * np.pi * thetas), axis=1) / dim
    return 20.0 * np.exp(-0.2 * root_mean_square) + np.exp(mean_cos) - 20.0 - np.e


def _classic(name: str, dim: int, reward: Callable[[np.ndarray], np.ndarray], at: float) -> TestFunction:
    optimum = np.full(dim, at)
    return TestFunction(name, dim, reward, optimum, float(reward(optimum[None])[0]))


# ---------------------------------------------------------------------------------------------- mixture
def gaussian_mixture(
    dim: int,
    n_local: int = 4,
    layout_seed: int = 0,
    spread: float = 3.0,
    global_width: float = 0.5,
    local_width: float = 1.0,
) -> TestFunction:
    """One narrow global peak (height 1) and ``n_local`` wide local peaks (heights 0.5–0.8).

    The peaks' centres are drawn uniformly in [-spread, spread]^D from ``layout_seed`` (the layout is part
    of the problem, not of a run's seed). Wide local peaks hold most of the volume, so a method that
    follows the bulk of its samples settles on one of them; the global peak is narrow.
    """
    dim = check_count(dim, "dim", 1, MAX_DIM)
    n_local = check_count(n_local, "n_local", 0, MAX_OPTIMA)
    rng = np.random.default_rng(layout_seed)
    centres = rng.uniform(-spread, spread, (n_local + 1, dim))
    heights = np.concatenate([[1.0], rng.uniform(0.5, 0.8, n_local)])
    widths = np.concatenate([[global_width], np.full(n_local, local_width)])

    def reward(thetas: np.ndarray) -> np.ndarray:
        squared = ((thetas[:, None, :] - centres[None]) ** 2).sum(axis=2)
        return (heights * np.exp(-0.5 * squared / widths**2)).sum(axis=1)

    location, value = refine_maximum(reward, centres[:1])
    return TestFunction(f"mixture{n_local + 1}", dim, reward, location, value)


def refine_maximum(
    reward: Callable[[np.ndarray], np.ndarray], starts: np.ndarray
) -> tuple[np.ndarray, float]:
    """The best local maximum of ``reward`` found by Nelder–Mead from each row of ``starts``.

    Nelder–Mead: derivative-free, so kinks do not stall it; tolerances are far below the finest
    benchmark target (0.01 % of the range).
    """
    best_x, best_value = starts[0], -np.inf
    for start in np.atleast_2d(starts):
        result = minimize(
            lambda x: -float(reward(x[None])[0]),
            start,
            method="Nelder-Mead",
            options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 20000 * len(start), "maxfev": 40000},
        )
        if -result.fun > best_value:
            best_x, best_value = np.asarray(result.x), float(-result.fun)
    return best_x, best_value


# ---------------------------------------------------------------------------------------------- registry
CLASSIC: dict[str, tuple[Callable[[np.ndarray], np.ndarray], float]] = {
    "sphere": (sphere_reward, 0.0),
    "ellipsoid": (ellipsoid_reward, 0.0),
    "rastrigin": (rastrigin_reward, 0.0),
    "rosenbrock": (rosenbrock_reward, 1.0),
    "schwefel": (schwefel_reward, SCHWEFEL_OPTIMUM),
    "ackley": (ackley_reward, 0.0),
}
FUNCTIONS: Sequence[str] = (*CLASSIC, "mixture")


def make_function(name: str, dim: int, **kwargs: float) -> TestFunction:
    """Build a test function by name: one of :data:`FUNCTIONS` (``mixture`` takes ``n_local``, ...)."""
    dim = check_count(dim, "dim", 1, MAX_DIM)
    if name == "mixture":
        return gaussian_mixture(dim, **kwargs)  # type: ignore[arg-type]
    if name not in CLASSIC:
        raise ValueError(f"unknown function {name!r}; choose from {list(FUNCTIONS)}")
    if kwargs:
        raise ValueError(f"function {name!r} takes no parameters, got {sorted(kwargs)}")
    if name == "rosenbrock" and dim < 2:
        raise ValueError("rosenbrock needs dim >= 2")
    reward, at = CLASSIC[name]
    return _classic(name, dim, reward, at)
