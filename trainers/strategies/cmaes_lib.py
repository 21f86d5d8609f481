"""LRA-CMA-ES and sep-CMA-ES of the ``cmaes`` package (what Optuna's ``CmaEsSampler`` runs), maximising.

Two strategies beside pycma's (:mod:`trainers.strategies.cmaes`), so that a comparison can use the
CMA-ES variants that are current elsewhere:

* ``lra-cma``: ``cmaes.CMA(..., lr_adapt=True)``, CMA-ES with learning-rate adaptation (Nomura, Akimoto
  & Ono, GECCO 2023): the mean's and the covariance's learning rates follow an estimate of the update's
  signal-to-noise ratio, which keeps CMA-ES stable on noisy and multimodal rewards without a larger
  population;
* ``sep-cma``: ``cmaes.SepCMA``, the diagonal CMA-ES (Ros & Hansen 2008): O(D) per update.

``cmaes`` minimises, so rewards are negated. Its objects draw their samples from a ``RandomState``; here
that is pointed at the strategy's own generator, so a seed fixes the run and the generator's state, saved
by :class:`~trainers.strategies.base.Strategy`, is the only randomness to save. ``get_state`` stores
exactly the fields an update changes (:data:`_FIELDS`: mean, σ, C, the evolution paths, the generation,
the recent best/worst values that the stop test reads, the cached eigendecomposition and, for
``lr_adapt``, the moving averages and learning rates), and ``set_state`` writes them into a fresh object
built with the same settings: no pickle, and a continued run is bit-identical to an uninterrupted one.

When ``cmaes``' own stop test (``should_stop``) fires, the strategy has *stopped*, as pycma's does with no
restarts left: the distribution stays, later batches are drawn from it and ``tell`` changes nothing. The
package does not say which of its tests fired, so the stop dict is :data:`STOP` (``{"should_stop": true}``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.extras import require
from dreps_gym.limits import MAX_POPULATION
from dreps_gym.validation import check_count, check_positive, check_samples
from trainers.strategies.base import Strategy, StrategyState, check_fixed_population, cma_info

#: Float fields of a ``cmaes`` object that an update changes: name in the object -> (name in the saved
#: arrays, whether only ``lr_adapt`` has it). ``_B``/``_D`` are the eigendecomposition CMA caches
#: between ``tell`` and the next ``ask`` (its computation rewrites ``_C``, so the cache is state too).
_ARRAYS = {
    "_mean": "mean", "_C": "C", "_p_sigma": "p_sigma", "_pc": "pc", "_funhist_values": "funhist",
    "_Emean": "Emean", "_ESigma": "ESigma",
}  # fmt: skip
_SCALARS = {"_sigma": "sigma", "_Vmean": "Vmean", "_VSigma": "VSigma", "_eta_mean": "eta_mean",
            "_eta_Sigma": "eta_Sigma"}  # fmt: skip
_LR_ONLY = frozenset({"_Emean", "_ESigma", "_Vmean", "_VSigma", "_eta_mean", "_eta_Sigma"})
_CACHE = {"_B": "B", "_D": "D"}
#: What a model file's ``es`` entries may name (the arrays are ``es.<name>``).
_FIELDS = frozenset(_ARRAYS.values()) | frozenset(_CACHE.values())


#: The smallest population: with fewer than 4 the package's rank-μ learning rate is 0.
MIN_POPSIZE = 4
#: The stop dict once ``should_stop()`` is true (the package names no reason).
STOP: dict[str, Any] = {"should_stop": True}


class _Normal:
    """``randn(n)`` for ``cmaes``, drawing from the strategy's numpy ``Generator``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def randn(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def _cmaes() -> Any:
    """The ``cmaes`` package, imported when such a strategy is first built (the ``cmaes`` extra)."""
    return require("cmaes", "the lra-cma and sep-cma strategies (the cmaes package)")


class _CmaesPackage(Strategy):
    """A ``cmaes`` optimiser behind the ask/tell interface; subclasses say which one.

    The initial covariance's scale becomes σ0 (the mean standard deviation) and its shape the initial C,
    so ``N(mean, cov)`` is the first search distribution as for the REPS family (sep-CMA keeps only the
    diagonal). Parameter: ``popsize`` (None: ``cmaes``' default ``4 + ⌊3 ln D⌋``).
    """

    defaults: ClassVar[dict[str, Any]] = {"popsize": None}
    #: Whether the optimiser keeps a full covariance (``cmaes.CMA``) or a diagonal (``cmaes.SepCMA``).
    full: ClassVar[bool] = True
    lr_adapt: ClassVar[bool] = False

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        self.params = self._validate({**self.defaults, **params})
        stds = np.sqrt(np.diag(self._policy.cov))
        self._sigma0 = check_positive(float(stds.mean()), "cov")
        self._shape0 = self._policy.cov / self._sigma0**2
        self._stopped = False
        self.best_reward = -math.inf
        self._pending: np.ndarray | None = None
        self._es = self._make_es()

    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy {self.name!r}: {', '.join(unknown)}")
        if params["popsize"] is not None:  # below 4 the rank-μ rate is 0 and cmaes divides by it
            params["popsize"] = check_count(params["popsize"], "popsize", MIN_POPSIZE, MAX_POPULATION)
        if not self.full and self.dim < 2:
            raise ValueError(f"{self.name} needs at least 2 parameters (the cmaes package's SepCMA), got 1")
        return params

    def _make_es(self) -> Any:
        """A fresh optimiser at the initial distribution, sampling from this strategy's generator."""
        cmaes = _cmaes()
        mean, popsize = self._policy.mean.copy(), self.params["popsize"]
        if np.any(np.abs(mean) >= 1e32):
            raise ValueError(f"{self.name}: the initial mean must be below 1e32 in absolute value")
        if self.full:
            es = cmaes.CMA(mean, self._sigma0, seed=0, population_size=popsize, cov=self._shape0.copy(),
                           lr_adapt=self.lr_adapt)  # fmt: skip
        else:
            es = cmaes.SepCMA(mean, self._sigma0, seed=0, population_size=popsize)
            es._C = np.diag(self._shape0).copy()
        es._funhist_values[:] = 0.0  # np.empty; every slot is written before the stop test reads it
        es._rng = _Normal(self._rng)
        return es

    # ------------------------------------------------------------------ what the trainer reads
    @property
    def batch_size(self) -> int:
        """The population to ask for next (``cmaes``' population size)."""
        return int(self._es.population_size)

    # ------------------------------------------------------------------ ask / tell
    def ask(self, n: int | None = None) -> np.ndarray:
        """``batch_size`` samples; ``n`` may be given but must equal it (the population is fixed)."""
        check_fixed_population(n, self.batch_size, self.name)
        if self._stopped:
            self._pending = self._policy.sample(self.batch_size, self._rng)
        else:
            self._pending = np.stack([self._es.ask() for _ in range(self.batch_size)])
        return self._pending.copy()

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        if self._pending is None:
            raise ValueError(f"{self.name} needs ask() before each tell()")
        if len(thetas) != len(self._pending):
            raise ValueError(f"thetas has {len(thetas)} rows but ask() gave {len(self._pending)}")
        if np.any(np.abs(thetas) >= 1e32):
            raise ValueError(f"{self.name}: thetas must be below 1e32 in absolute value")
        self._pending = None
        self.best_reward = max(self.best_reward, float(rewards.max()))
        old_policy, stop = self.policy, {}
        if not self._stopped:
            self._es.tell([(theta, -float(r)) for theta, r in zip(thetas, rewards, strict=True)])
            self._policy = self._current_gaussian()
            self.n_updates += 1
            with np.errstate(invalid="ignore"):  # sep-CMA's test takes √C, negative entries included
                self._stopped = bool(self._es.should_stop())
            if self._stopped:
                stop = self._stop = dict(STOP)
        sigma = self._es._sigma
        return cma_info(self._policy, old_policy, sigma, rewards, self.best_reward, stop, self._stopped)

    def _current_gaussian(self) -> Gaussian:
        """The distribution the next ``ask`` samples: N(m, σ² B D² Bᵀ) from the optimiser's own
        decomposition of C (sep-CMA: N(m, σ² D²), diagonal).

        An update with a large population can leave C with negative entries (sep-CMA) or eigenvalues
        (CMA); ``cmaes`` samples with them raised to 1e-8, so the policy is built from that decomposition,
        not from C. The decomposition is the one ``ask`` would compute and cache (CMA rewrites C from
        it), so computing it here changes no sample.
        """
        mean = np.asarray(self._es._mean, dtype=np.float64).copy()
        sigma2 = float(self._es._sigma) ** 2
        if not self.full:
            return Gaussian.diagonal(mean, sigma2 * np.asarray(self._es._eigen_decomposition()) ** 2)
        basis, scales = self._es._eigen_decomposition()
        cov = sigma2 * (basis * scales**2) @ basis.T
        return Gaussian(mean, 0.5 * (cov + cov.T))

    # ------------------------------------------------------------------ persistence
    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        scalars = {key: float(getattr(self._es, attr)) for attr, key in _SCALARS.items() if self._has(attr)}
        data.update(
            params=self.params,
            es={
                "sigma0": self._sigma0,
                "generation": int(self._es._g),
                "stopped": self._stopped,
                "best_reward": self.best_reward if math.isfinite(self.best_reward) else None,
                **scalars,
            },
        )
        for attr, key in {**_ARRAYS, **_CACHE}.items():
            value = getattr(self._es, attr, None) if self._has(attr) else None
            if value is not None:
                arrays[f"es.{key}"] = np.array(value, dtype=np.float64)
        if self._pending is not None:
            arrays["pending"] = self._pending
        return data, arrays

    def _has(self, attr: str) -> bool:
        return self.lr_adapt or attr not in _LR_ONLY

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        state = data.get("es")
        if not isinstance(state, dict):
            raise ValueError(f"{self.name} state: data lacks 'es'")
        unexpected = sorted(set(arrays) - {"mean", "cov", "pending"} - {f"es.{k}" for k in _FIELDS})
        if unexpected:
            raise ValueError(f"{self.name} state: unexpected array(s) {unexpected}")
        dim = len(self._shape0)
        super().set_state(data, arrays)
        if self.dim != dim:
            raise ValueError(f"{self.name} state: the saved policy has dimension {self.dim}, this one {dim}")
        self.params = self._validate({**self.defaults, **data.get("params", {})})
        saved_policy = self._policy
        self._sigma0 = check_positive(_finite(state.get("sigma0"), "es.sigma0"), "es.sigma0")
        self._es = self._make_es()  # σ0 sets the stop test's tolerance; the rest is overwritten
        self._restore_es(state, arrays)
        self._stopped = bool(state.get("stopped", False))
        self._stop = dict(STOP) if self._stopped else {}
        best = state.get("best_reward")
        self.best_reward = -math.inf if best is None else _finite(best, "es.best_reward")
        self._pending = np.asarray(arrays["pending"], dtype=np.float64) if "pending" in arrays else None
        if self._pending is not None and self._pending.shape != (self.batch_size, self.dim):
            raise ValueError(f"{self.name} state: pending must have shape ({self.batch_size}, {self.dim})")
        restored = self._current_gaussian()
        if not np.allclose(restored.mean, saved_policy.mean, rtol=1e-12, atol=1e-12) or not np.allclose(
            restored.cov, saved_policy.cov, rtol=1e-9, atol=1e-300
        ):
            raise ValueError(f"{self.name} state: es.mean/es.C/es.sigma disagree with the saved mean/cov")
        self._policy = restored

    def _restore_es(self, state: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Write the saved fields into the fresh optimiser, each checked for its shape and range."""
        es = self._es
        generation = state.get("generation")
        es._g = check_count(generation, f"{self.name} state: es.generation", 0)
        for attr, key in _SCALARS.items():
            if self._has(attr):
                setattr(es, attr, _finite(state.get(key), f"es.{key}"))
        if not es._sigma > 0:
            raise ValueError(f"{self.name} state: es.sigma must be positive, got {es._sigma!r}")
        for attr, key in {**_ARRAYS, **_CACHE}.items():
            if not self._has(attr):
                continue
            current = getattr(es, attr, None)
            if f"es.{key}" not in arrays:
                if attr in _CACHE:
                    continue  # no cached decomposition: the next ask computes it
                raise ValueError(f"{self.name} state: arrays lack es.{key}")
            value = np.array(arrays[f"es.{key}"], dtype=np.float64)
            shape = np.shape(current) if current is not None else _cache_shape(key, self.dim, self.full)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(f"{self.name} state: es.{key} must be finite with shape {shape}")
            setattr(es, attr, value)


def _cache_shape(key: str, dim: int, full: bool) -> tuple[int, ...]:
    return (dim, dim) if key == "B" and full else (dim,)


def _finite(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"state: {field} must be a finite number, got {value!r}")
    return float(value)


class LRACMA(_CmaesPackage):
    """LRA-CMA-ES: ``cmaes.CMA(..., lr_adapt=True)``, CMA-ES with learning-rate adaptation."""

    name = "lra-cma"
    lr_adapt = True


class SepCMA(_CmaesPackage):
    """sep-CMA-ES: ``cmaes.SepCMA``, a diagonal covariance (O(D) per update)."""

    name = "sep-cma"
    full = False
