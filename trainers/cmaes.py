"""CMA-ES (pycma) behind the same ask/tell interface as REPS and DREPS, maximising rewards.

pycma draws its samples with ``np.random`` unless told otherwise; here its ``randn`` option is pointed at
the strategy's own generator, so a seed fixes the run and ``get_state``/``set_state`` resume it exactly
(pycma's object is pickled into the saved arrays, the generator's state into the JSON data).
"""

from __future__ import annotations

import pickle
from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.validation import check_count, check_positive, check_samples
from trainers.base_strategy import Strategy, StrategyState


class _GeneratorNormal:
    """``randn(lam, N)`` for pycma, drawing from a numpy ``Generator`` (picklable, unlike a lambda)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMAES(Strategy):
    """pycma's ``CMAEvolutionStrategy`` with population = the number asked for in the first ``ask``.

    The initial covariance's scale becomes σ0 (its mean standard deviation) and its shape pycma's
    ``CMA_stds``, so ``N(mean, cov)`` is the first search distribution as for the REPS family.
    Parameters: ``popsize`` (None: taken from the first ``ask``), ``cma_options`` (extra pycma options).
    """

    name = "cmaes"
    defaults: ClassVar[dict[str, Any]] = {"popsize": None, "cma_options": None}

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy 'cmaes': {', '.join(unknown)}")
        self.params = {**self.defaults, **params}
        if self.params["popsize"] is not None:
            self.params["popsize"] = check_count(self.params["popsize"], "popsize", 2)
        if self.params["cma_options"] is not None and not isinstance(self.params["cma_options"], dict):
            raise ValueError("cma_options must be a mapping of pycma options")
        self._es: Any = None
        self._pending: np.ndarray | None = None

    def _make_es(self, popsize: int) -> Any:
        import cma

        stds = np.sqrt(np.diag(self._policy.cov))
        sigma0 = check_positive(float(stds.mean()), "cov")
        options = {
            "popsize": popsize,
            "CMA_stds": (stds / sigma0).tolist(),
            "randn": _GeneratorNormal(self._rng),
            "seed": np.nan,
            "verbose": -9,
            **(self.params["cma_options"] or {}),
        }
        return cma.CMAEvolutionStrategy(self._policy.mean.tolist(), sigma0, options)

    def ask(self, n: int) -> np.ndarray:
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"n must be an integer >= 2 for CMA-ES, got {n!r}")
        if self._es is None:
            self._es = self._make_es(self.params["popsize"] or int(n))
        if int(n) != self._es.popsize:
            raise ValueError(f"CMA-ES was built for populations of {self._es.popsize}, asked for {n}")
        self._pending = np.asarray(self._es.ask(), dtype=np.float64)
        return self._pending.copy()

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        if self._es is None or self._pending is None:
            raise ValueError("CMA-ES needs ask() before each tell()")
        old_policy = self.policy
        self._es.tell(list(thetas), list(-rewards))
        self._pending = None
        self._policy = self._current_gaussian()
        self.n_updates += 1
        return {
            "kl": self._policy.kl(old_policy),
            "entropy": self._policy.entropy(),
            "sigma": float(self._es.sigma),
            "guard": "none",
            "reward_mean": float(rewards.mean()),
            "reward_max": float(rewards.max()),
        }

    def _current_gaussian(self) -> Gaussian:
        """pycma's distribution N(m, σ² C) (C including the CMA_stds scaling), made symmetric PD."""
        cov = self._es.sigma**2 * np.asarray(self._es.sm.covariance_matrix, dtype=np.float64)
        scaling = np.asarray(self._es.sigma_vec.scaling, dtype=np.float64) * np.ones(self.dim)
        cov = scaling[:, None] * cov * scaling[None, :]
        return Gaussian(np.asarray(self._es.mean, dtype=np.float64), 0.5 * (cov + cov.T))

    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        data["params"] = self.params
        if self._es is not None:
            self._es.opts["randn"] = None  # the generator's state is saved separately
            blob = pickle.dumps(self._es)
            self._es.opts["randn"] = _GeneratorNormal(self._rng)
            arrays["cma_pickle"] = np.frombuffer(blob, dtype=np.uint8)
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        self.params = {**self.defaults, **data.get("params", {})}
        self._es, self._pending = None, None
        if "cma_pickle" in arrays:
            self._es = pickle.loads(np.asarray(arrays["cma_pickle"], dtype=np.uint8).tobytes())
            self._es.opts["randn"] = _GeneratorNormal(self._rng)
