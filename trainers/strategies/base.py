"""The ask/tell strategy interface (pycma's shape), independent of environments and of torch.

A strategy proposes parameter vectors (``ask``) and learns from their rewards (``tell``); it never sees an
environment. The trainer owns rollouts, logging, callbacks and persistence, so anything with this
interface (REPS, DREPS, CMA-ES, a user's own) plugs into the same trainer.

Writing your own strategy: subclass :class:`Strategy`, implement ``ask``, ``tell``, ``mean``, ``cov`` and,
if it has state beyond the Gaussian and the random generator, extend ``get_state``/``set_state`` so that
``save``/``load`` resume it exactly.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.limits import MAX_DIM, MAX_POPULATION
from dreps_gym.validation import check_count, check_seed

#: What ``get_state`` returns: JSON-serialisable data, and named numpy arrays.
StrategyState = tuple[dict[str, Any], dict[str, np.ndarray]]


def check_population(n: object) -> int:
    """The ``n`` of ``ask(n)``: a positive integer, at most :data:`dreps_gym.limits.MAX_POPULATION`."""
    return check_count(n, "n", 1, MAX_POPULATION)


def check_fixed_population(n: object, batch_size: int, who: str) -> None:
    """The ``n`` of ``ask(n)`` of a strategy whose population is fixed (a CMA-ES): None or ``batch_size``."""
    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer))):
        raise ValueError(f"n must be an integer ({who}'s batch_size, {batch_size}), got {n!r}")
    if n is not None and int(n) != batch_size:
        raise ValueError(
            f"n={n}: {who} asks for populations of {batch_size} (its batch_size; set popsize= to change it)"
        )


def cma_info(new: Gaussian, old: Gaussian, sigma: float, rewards: np.ndarray, best: float) -> dict[str, Any]:
    """The ``tell`` info keys a CMA-ES reports (pycma's and the ``cmaes`` package's alike)."""
    return {
        "kl": new.kl(old),
        "entropy": new.entropy(),
        "sigma": float(sigma),
        "guard": "none",
        "reward_mean": float(rewards.mean()),
        "reward_max": float(rewards.max()),
        "best_reward": best,
    }


#: ``bit_generator.state`` of a ``PCG64`` generator: the key, and the bound of each integer in it.
_PCG64_BOUNDS = {"state": 2**128, "inc": 2**128}


def restore_generator(rng: np.random.Generator, state: object, field: str) -> None:
    """Set ``rng``'s state from a saved ``bit_generator.state``, after checking every value's range.

    numpy raises ``OverflowError`` for an out-of-range integer and accepts some wrong values silently
    (``has_uint32 = 5``); a saved state is checked here instead, naming ``field``.
    """
    kind = type(rng.bit_generator).__name__
    if not isinstance(state, dict) or set(state) != {"bit_generator", "state", "has_uint32", "uinteger"}:
        raise ValueError(
            f"{field}: must be a {kind} generator state (bit_generator, state, has_uint32, uinteger)"
        )
    if state["bit_generator"] != kind or kind != "PCG64":
        raise ValueError(f"{field}.bit_generator: must be 'PCG64', got {state['bit_generator']!r}")
    inner = state["state"]
    if not isinstance(inner, dict) or set(inner) != set(_PCG64_BOUNDS):
        raise ValueError(f"{field}.state: must map 'state' and 'inc' to integers")
    for key, bound in (*_PCG64_BOUNDS.items(), ("has_uint32", 2), ("uinteger", 2**32)):
        value = inner[key] if key in _PCG64_BOUNDS else state[key]
        where = f"{field}.state.{key}" if key in _PCG64_BOUNDS else f"{field}.{key}"
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < bound:
            raise ValueError(f"{where}: must be an integer in [0, {bound}), got {str(value)[:60]}")
    rng.bit_generator.state = state


def largest_std(cov: np.ndarray) -> float:
    """Square root of the largest eigenvalue; NaN if the matrix holds inf/NaN (never given to LAPACK)."""
    if not np.all(np.isfinite(cov)):
        return float("nan")
    return float(np.sqrt(max(float(np.linalg.eigvalsh(cov)[-1]), 0.0)))


class Strategy(abc.ABC):
    """Base class of every strategy: a search distribution plus an ask/tell loop. Rewards are maximised."""

    #: Registry name (``make_strategy(name, ...)``), also stored in save files.
    name: str = "strategy"
    #: IPOP bookkeeping read by the trainer and the harness; strategies that restart update them.
    _stopped: bool = False
    _restart: int = 0

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None) -> None:
        if np.ndim(mean) == 1 and np.size(mean) > MAX_DIM:
            raise ValueError(f"mean has {np.size(mean):,} parameters; a strategy has at most {MAX_DIM:,}")
        self._policy = Gaussian(mean, cov)
        self._rng = np.random.default_rng(check_seed(seed))
        self.n_updates = 0

    # ------------------------------------------------------------------ the search distribution
    @property
    def policy(self) -> Gaussian:
        """The current search distribution."""
        return self._policy

    @property
    def mean(self) -> np.ndarray:
        return self.policy.mean

    @property
    def cov(self) -> np.ndarray:
        return self.policy.cov

    @property
    def dim(self) -> int:
        return self.policy.dim

    @property
    def stopped(self) -> bool:
        """True once the strategy's own stop test fired with no restarts left: the distribution is final."""
        return self._stopped

    @property
    def restarts_done(self) -> int:
        return self._restart

    # ------------------------------------------------------------------ ask / tell
    def ask(self, n: int) -> np.ndarray:
        """Draw ``n`` parameter vectors, shape ``(n, D)``, from the current policy."""
        return self.policy.sample(check_population(n), self._rng)

    @abc.abstractmethod
    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Update the policy from evaluated parameters and their rewards; return an info dict."""

    # ------------------------------------------------------------------ persistence
    def get_state(self) -> StrategyState:
        """Everything needed to resume this strategy bit for bit (see :meth:`set_state`)."""
        data = {"name": self.name, "n_updates": self.n_updates, "rng": self._rng.bit_generator.state}
        arrays = {"mean": self.policy.mean, "cov": self.policy.cov}
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`get_state` returned."""
        self._policy = Gaussian(arrays["mean"], arrays["cov"])
        restore_generator(self._rng, data["rng"], "rng")
        self.n_updates = check_count(data["n_updates"], "n_updates")
