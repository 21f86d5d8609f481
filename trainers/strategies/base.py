"""The ask/tell strategy interface (pycma's shape), independent of environments and of torch.

A strategy proposes parameter vectors (``ask``) and learns from their rewards (``tell``); it never sees an
environment. The trainer owns rollouts, logging, callbacks and persistence, so anything with this
interface (REPS, DREPS, CMA-ES, a user's own) plugs into the same trainer.

Writing your own strategy: subclass :class:`Strategy`, implement ``ask``, ``tell``, ``mean``, ``cov`` and,
if it has state beyond the Gaussian and the random generator, extend ``get_state``/``set_state`` so that
``save``/``load`` resume it exactly. Its ``tell`` returns the keys of :data:`INFO_KEYS` (with
:func:`common_info` for the usual ones); a strategy with a stop test of its own halts when it fires and
says why in ``stop()`` (pycma's ``OOOptimizer.stop()``), which is what the restart controller
(:mod:`trainers.strategies.restarts`) restarts on.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.limits import MAX_COUNT, MAX_DIM, MAX_POPULATION
from dreps_gym.numerics import mean_of
from dreps_gym.validation import check_count, check_seed

#: What ``get_state`` returns: JSON-serialisable data, and named numpy arrays.
StrategyState = tuple[dict[str, Any], dict[str, np.ndarray]]

#: The keys every strategy's ``tell`` info holds, with their types. A strategy adds its own:
#: the REPS family ``eta``, ``ess``, ``n_samples``, ``step_size_factor``, ...; DREPS ``nu``, ``omega``,
#: ``n_low``, ``n_high``, the clusters; a CMA-ES ``sigma`` and ``best_reward``; a restarting strategy
#: (:class:`~trainers.strategies.restarts.Restarts`) ``restart`` (the run's number), ``restarted`` (this
#: ``tell`` began a new run) and ``n_optima``.
#:
#: * ``kl``: KL(new policy ‖ old policy), 0 when nothing was learnt;
#: * ``entropy``: the new policy's differential entropy;
#: * ``guard``: the KL guard's rung (``"none"`` for a strategy without one; ``docs/algorithm.md``);
#: * ``reward_mean``, ``reward_max``: of this batch;
#: * ``stop``: the reasons this ``tell`` ended the run, reason -> value (``{}`` on every other ``tell``);
#: * ``stopped``: the strategy has halted: its distribution is final, later ``tell`` calls learn nothing;
#: * ``popsize``: the number of rollouts told.
INFO_KEYS: dict[str, type | tuple[type, ...]] = {
    "kl": float, "entropy": float, "guard": str, "reward_mean": float, "reward_max": float, "stop": dict,
    "stopped": bool, "popsize": int,
}  # fmt: skip


def common_info(
    new: Gaussian, old: Gaussian, rewards: np.ndarray, stop: dict[str, Any], stopped: bool
) -> dict[str, Any]:
    """The :data:`INFO_KEYS` of a ``tell`` that moved the policy from ``old`` to ``new`` without a guard."""
    return {
        "kl": new.kl(old),
        "entropy": new.entropy(),
        "guard": "none",
        "reward_mean": mean_of(rewards),
        "reward_max": float(rewards.max()),
        "stop": stop,
        "stopped": stopped,
        "popsize": len(rewards),
    }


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


def cma_info(
    new: Gaussian,
    old: Gaussian,
    sigma: float,
    rewards: np.ndarray,
    best: float,
    stop: dict[str, Any],
    stopped: bool,
) -> dict[str, Any]:
    """The ``tell`` info keys a CMA-ES reports (pycma's and the ``cmaes`` package's alike); ``stop`` are
    the reasons this ``tell`` stopped it (``{}`` else)."""
    return {
        "kl": new.kl(old),
        "entropy": new.entropy(),
        "sigma": float(sigma),
        "guard": "none",
        "reward_mean": float(rewards.mean()),
        "reward_max": float(rewards.max()),
        "best_reward": best,
        "stop": stop,
        "stopped": stopped,
        "popsize": len(rewards),
    }


def check_stop(value: object, field: str, values: dict[str, Any] | None = None) -> dict[str, Any]:
    """A saved stop dict: reason -> a JSON scalar. A file from before the stop dicts holds a reason's
    name ("" for none): it becomes ``{reason: values[reason]}`` (its threshold)."""
    if value is None or value == "":
        return {}
    if isinstance(value, str) and values is not None and value in values:
        return {value: values[value]}
    scalars = (bool, int, float, str, type(None))
    if not isinstance(value, dict) or not all(
        isinstance(k, str)
        and (isinstance(v, scalars) or (isinstance(v, list) and all(isinstance(x, scalars) for x in v)))
        for k, v in value.items()
    ):
        raise ValueError(f"{field}: must map stop reasons to numbers or strings, got {str(value)[:60]}")
    return dict(value)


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
    #: Stop reasons after which a restart controller does not restart either (pycma's ``ftarget``, ...).
    final_stops: frozenset[str] = frozenset()
    #: Whether the strategy has halted, and why (see :meth:`stop`); a strategy with a stop test sets them.
    _stopped: bool
    _stop: dict[str, Any]

    def __init__(
        self, mean: np.ndarray, cov: np.ndarray, seed: int | np.random.Generator | None = None
    ) -> None:
        """``seed``: an integer (or None), or a ``Generator`` to draw from (a restart's next run draws
        from the generator of the runs before it)."""
        if np.ndim(mean) == 1 and np.size(mean) > MAX_DIM:
            raise ValueError(f"mean has {np.size(mean):,} parameters; a strategy has at most {MAX_DIM:,}")
        self._policy = Gaussian(mean, cov)
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(check_seed(seed))
        self.n_updates = 0
        self._stopped, self._stop = False, {}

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
    def batch_size(self) -> int | None:
        """The population to ask for next when the strategy fixes it (a CMA-ES's ``popsize``), else None:
        the caller chooses ``n``."""
        return None

    @property
    def stopped(self) -> bool:
        """True once the strategy's own stop test fired (with no restarts left): the distribution is final."""
        return self._stopped

    @property
    def restarts_done(self) -> int:
        """Restarts made so far: 0 unless the strategy is run by a restart controller."""
        return 0

    @property
    def restarts_left(self) -> int:
        """Restarts a controller may still make: 0 for a strategy that does not restart."""
        return 0

    def stop(self) -> dict[str, Any]:
        """Why the strategy has stopped, reason -> value (pycma's ``OOOptimizer.stop()``): ``{}`` while it
        runs, e.g. ``{"tolstd": 0.001}`` or pycma's ``{"tolfun": 1e-11}`` once its stop test fired."""
        return dict(self._stop)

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
        self.n_updates = check_count(data["n_updates"], "n_updates", 0, MAX_COUNT)
