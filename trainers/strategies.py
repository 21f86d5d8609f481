"""REPS, nDREPS and DREPS as ask/tell strategies (pycma's shape), plus the registry ``make_strategy``.

A strategy keeps the policy, its random generator and the FIFO buffer of reused rollouts; the maths is
in :mod:`dreps_gym`. Reused samples come from earlier policies, so by default each update weights them
with the balance heuristic: the sampling density p is the mixture of the policies that drew the samples
kept, in proportion to how many of each are kept (``reuse_weighting="mixture"``). ``"none"`` treats
them as if drawn from the current policy (p = q), as plain sample reuse does.

Importing this module never imports torch or SB3.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian, cluster_samples, update_policy
from dreps_gym.adaptation import CENTRES, RATES, FitRule
from dreps_gym.dreps import KL_TOLERANCE, MAX_BACKTRACKS
from dreps_gym.numerics import logsumexp_rows, mean_of
from dreps_gym.validation import (
    check_count,
    check_fraction,
    check_non_negative,
    check_positive,
    check_samples,
)
from trainers.base_strategy import Strategy, StrategyState, check_population
from trainers.cmaes import CMAES

REUSE_WEIGHTINGS = ("mixture", "none")
#: ``variant="paper"`` reproduces the paper's algorithm exactly; ``"improved"`` is issue 12's default
#: (see :mod:`dreps_gym.adaptation` and ``docs/readme_fragments/algo.md`` for the ablation behind it).
VARIANTS = ("paper", "improved")
#: What each variant sets for the parameters left at None (an explicit value always wins).
VARIANT_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"centre": "new", "cov_rate": "one"},
    "improved": {"centre": "new", "cov_rate": "ess"},
}


class REPS(Strategy):
    """Episodic REPS (DESIGN §4) with sample reuse and the KL guard.

    Parameters: ``epsilon`` (KL bound), ``n_reuse`` (how many earlier rollouts are kept, FIFO),
    ``reuse_weighting`` ("mixture" | "none"), ``kl_tolerance`` (the guard passes KL ≤ ε(1 + tol)),
    ``variant`` ("paper" | "improved": the presets of the next two), ``centre`` ("new": the paper's WMLE
    covariance about the new mean; "old": about the old mean) and ``cov_rate`` ("one": the fitted
    covariance; "ess": a step toward it at a rate set by the weights' effective sample size); see
    :class:`dreps_gym.adaptation.FitRule`.
    REPS is the baseline, so its default is the paper's update.
    """

    name = "reps"
    #: Default parameter values; subclasses extend them. Keys are the accepted keyword arguments.
    defaults: ClassVar[dict[str, Any]] = {
        "epsilon": 0.5,
        "n_reuse": 400,
        "reuse_weighting": "mixture",
        "kl_tolerance": KL_TOLERANCE,
        "variant": "paper",
        "centre": None,
        "cov_rate": None,
    }

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy {self.name!r}: {', '.join(unknown)}")
        self.params = self._validate({**self.defaults, **params})
        self._buffer_thetas = np.zeros((0, self.dim))
        self._buffer_rewards = np.zeros(0)
        self._buffer_batch = np.zeros(0, dtype=np.int64)
        self._batch_policies: dict[int, Gaussian] = {}

    # ------------------------------------------------------------------ configuration
    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        params["epsilon"] = check_positive(params["epsilon"], "epsilon")
        params["n_reuse"] = check_count(params["n_reuse"], "n_reuse")
        params["kl_tolerance"] = check_non_negative(params["kl_tolerance"], "kl_tolerance")
        if params["reuse_weighting"] not in REUSE_WEIGHTINGS:
            raise ValueError(
                f"reuse_weighting must be one of {REUSE_WEIGHTINGS}, got {params['reuse_weighting']!r}"
            )
        if params["variant"] not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {params['variant']!r}")
        if params["centre"] is not None and params["centre"] not in CENTRES:
            raise ValueError(f"centre must be one of {CENTRES} or None, got {params['centre']!r}")
        if params["cov_rate"] is not None and params["cov_rate"] not in RATES:
            raise ValueError(f"cov_rate must be one of {RATES} or None, got {params['cov_rate']!r}")
        return params

    def _setting(self, key: str) -> Any:
        """A variant-controlled parameter: its explicit value, else the variant's preset."""
        value = self.params[key]
        return VARIANT_PRESETS[self.params["variant"]][key] if value is None else value

    @property
    def fit_rule(self) -> FitRule:
        """How this strategy's weighted samples become its next policy."""
        return FitRule(self._setting("centre"), self._setting("cov_rate"))

    # ------------------------------------------------------------------ ask / tell
    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Update from rollouts drawn from the current policy; returns the update's info dict."""
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        batch_id = self.n_updates
        self._batch_policies[batch_id] = self.policy
        all_thetas = np.concatenate([self._buffer_thetas, thetas])
        all_rewards = np.concatenate([self._buffer_rewards, rewards])
        all_batches = np.concatenate([self._buffer_batch, np.full(len(rewards), batch_id)])
        log_sampling = self._log_sampling(all_thetas, all_batches)
        new_policy, info = self._update(all_thetas, all_rewards, log_sampling)
        self._policy = new_policy
        self.n_updates += 1
        self._keep_recent(all_thetas, all_rewards, all_batches)
        info.update(
            n_samples=len(all_rewards),
            reward_mean=mean_of(rewards),
            reward_max=float(rewards.max()),
        )
        return info

    def _update(
        self, thetas: np.ndarray, rewards: np.ndarray, log_sampling: np.ndarray
    ) -> tuple[Gaussian, dict[str, Any]]:
        return update_policy(
            thetas,
            rewards,
            self.policy,
            epsilon=self.params["epsilon"],
            log_sampling=log_sampling,
            kl_tolerance=self.params["kl_tolerance"],
            fit_rule=self.fit_rule,
        )

    def _log_sampling(self, thetas: np.ndarray, batches: np.ndarray) -> np.ndarray:
        """log p(θ_k): the balance-heuristic mixture of the policies that drew the kept samples."""
        if self.params["reuse_weighting"] == "none":
            return self.policy.logpdf(thetas)
        ids, counts = np.unique(batches, return_counts=True)
        log_terms = np.column_stack([self._batch_policies[int(i)].logpdf(thetas) for i in ids])
        return logsumexp_rows(log_terms + np.log(counts / counts.sum()))

    def _keep_recent(self, thetas: np.ndarray, rewards: np.ndarray, batches: np.ndarray) -> None:
        keep = self.params["n_reuse"]
        start = max(0, len(rewards) - keep)
        self._buffer_thetas, self._buffer_rewards = thetas[start:], rewards[start:]
        self._buffer_batch = batches[start:]
        live = set(np.unique(self._buffer_batch).tolist())
        self._batch_policies = {k: v for k, v in self._batch_policies.items() if k in live}

    # ------------------------------------------------------------------ persistence
    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        ids = sorted(self._batch_policies)
        data.update(params=self.params, batch_ids=ids)
        arrays.update(
            buffer_thetas=self._buffer_thetas,
            buffer_rewards=self._buffer_rewards,
            buffer_batch=self._buffer_batch,
            batch_means=np.array([self._batch_policies[i].mean for i in ids]).reshape(len(ids), self.dim),
            batch_covs=np.array([self._batch_policies[i].cov for i in ids]).reshape(
                len(ids), self.dim, self.dim
            ),
        )
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        # A state saved before ``variant`` existed was trained with the paper's algorithm: resume it so.
        self.params = self._validate({**self.defaults, "variant": "paper", **data["params"]})
        self._buffer_thetas = np.asarray(arrays["buffer_thetas"], dtype=np.float64).reshape(-1, self.dim)
        self._buffer_rewards = np.asarray(arrays["buffer_rewards"], dtype=np.float64)
        self._buffer_batch = np.asarray(arrays["buffer_batch"], dtype=np.int64)
        self._batch_policies = {
            int(i): Gaussian(m, c)
            for i, m, c in zip(data["batch_ids"], arrays["batch_means"], arrays["batch_covs"], strict=True)
        }


class DREPS(REPS):
    """Dual REPS (DESIGN §5–6): repulsive low-reward clusters and attractive high-reward clusters.

    Extra parameters: ``xi`` (min KL to each low cluster), ``chi`` (max KL to each high cluster),
    ``nu_min`` (minimum total repulsion, in units of the batch's reward range), ``nu_split``
    ("paper" | "equal"), ``n_clusters`` (k-means clusters per clustering), ``n_low``/``n_high`` (caps on
    the repulsive/attractive clusters), ``selection`` ("two-means" | "fixed"), ``rho`` (eq. 4 weight,
    None: 10/D), ``tau`` (low-reward transform offset), ``max_backtracks`` (KL-guard halvings),
    ``low_shrinkage`` (repulsors' covariance pulled toward the policy's; 1: means only, see
    :func:`dreps_gym.cluster_samples`).
    Defaults are the paper's 2-D DREPS (up to 4 repulsive clusters chosen by the 2-means, 1 attractive)
    with issue 12's improved fit (``variant="improved"``); ``variant="paper"`` is the paper's algorithm.
    """

    name = "dreps"
    defaults: ClassVar[dict[str, Any]] = {
        **REPS.defaults,
        "xi": 5.0,
        "chi": None,
        "nu_min": 0.002,
        "nu_split": "paper",
        "n_clusters": 6,
        "n_low": 4,
        "n_high": 1,
        "selection": "two-means",
        "rho": None,
        "tau": 0.1,
        "max_backtracks": MAX_BACKTRACKS,
        "low_shrinkage": 1.0,
        "variant": "improved",
    }

    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        params = super()._validate(params)
        params["xi"] = check_non_negative(params["xi"], "xi")
        params["chi"] = (
            2.0 * params["epsilon"] if params["chi"] is None else check_non_negative(params["chi"], "chi")
        )
        if np.ndim(params["nu_min"]) != 0:
            raise ValueError(
                "nu_min must be one number on a strategy (its clusters change every update, so per-cluster"
                f" values cannot be given), got {params['nu_min']!r}"
            )
        params["nu_min"] = check_non_negative(params["nu_min"], "nu_min")
        for key in ("n_low", "n_high", "max_backtracks"):
            params[key] = check_count(params[key], key)
        params["n_clusters"] = check_count(params["n_clusters"], "n_clusters", 1)
        if params["rho"] is not None:
            params["rho"] = check_positive(params["rho"], "rho")
        params["tau"] = check_positive(params["tau"], "tau")
        if params["selection"] not in ("two-means", "fixed"):
            raise ValueError(f"selection must be 'two-means' or 'fixed', got {params['selection']!r}")
        if params["low_shrinkage"] is not None:
            params["low_shrinkage"] = check_fraction(params["low_shrinkage"], "low_shrinkage")
        if params["nu_split"] not in ("paper", "equal"):
            raise ValueError(f"nu_split must be 'paper' or 'equal', got {params['nu_split']!r}")
        return params

    def _update(
        self, thetas: np.ndarray, rewards: np.ndarray, log_sampling: np.ndarray
    ) -> tuple[Gaussian, dict[str, Any]]:
        p = self.params
        low, high = cluster_samples(
            thetas,
            rewards,
            self.policy,
            p["n_clusters"],
            p["n_low"],
            p["n_high"],
            p["rho"],
            p["tau"],
            p["selection"],
            p["low_shrinkage"],
        )
        new_policy, info = update_policy(
            thetas,
            rewards,
            self.policy,
            low=low,
            high=high,
            epsilon=p["epsilon"],
            xi=p["xi"],
            chi=p["chi"],
            nu_min=p["nu_min"],
            log_sampling=log_sampling,
            nu_split=p["nu_split"],
            kl_tolerance=p["kl_tolerance"],
            max_backtracks=p["max_backtracks"],
            fit_rule=self.fit_rule,
        )
        info["clusters_low"] = [(g.mean, g.cov) for g in low]
        info["clusters_high"] = [(g.mean, g.cov) for g in high]
        return new_policy, info


class NDREPS(DREPS):
    """nDREPS: DREPS with repulsive clusters only (the paper's 2-D variant: up to three, no attractor)."""

    name = "ndreps"
    defaults: ClassVar[dict[str, Any]] = {**DREPS.defaults, "n_low": 3, "n_high": 0, "nu_min": 0.005}


class RandomSearch(Strategy):
    """Pure random search: always sample the initial distribution; the policy mean is the best θ so far.

    The floor any learning strategy must beat on a budget: same sampling, no learning. The policy's
    covariance stays the initial one.

    The reported mean is the best *evaluated* point, and the initial mean is one of them: until the
    first ``tell``, every ``ask`` returns the initial mean itself as its first row (the others are
    random), so its reward is measured within the budget like any sample's, and the mean only moves to
    a sample that beats it. Ask/tell stay pure (the strategy never evaluates anything) and the mean can
    never end worse than the demonstration it started from.
    """

    name = "random"
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        if params:
            raise ValueError(f"unknown parameter(s) for strategy 'random': {', '.join(sorted(params))}")
        self.params: dict[str, Any] = {}
        self._sampling = self.policy
        self.best_reward = -np.inf

    def ask(self, n: int) -> np.ndarray:
        thetas = self._sampling.sample(check_population(n), self._rng)
        if self.n_updates == 0:
            thetas[0] = self._sampling.mean
        return thetas

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Keep the best evaluated θ; the initial mean counts once it is among ``thetas`` (see above)."""
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        old_policy = self.policy
        best = int(np.argmax(rewards))
        if rewards[best] > self.best_reward:
            self.best_reward = float(rewards[best])
            self._policy = Gaussian(thetas[best], self._sampling.cov)
        self.n_updates += 1
        return {
            "kl": self.policy.kl(old_policy),
            "entropy": self.policy.entropy(),
            "guard": "none",
            "reward_mean": mean_of(rewards),
            "reward_max": float(rewards.max()),
        }

    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        data["best_reward"] = self.best_reward if np.isfinite(self.best_reward) else None
        arrays.update(sampling_mean=self._sampling.mean, sampling_cov=self._sampling.cov)
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        self._sampling = Gaussian(arrays["sampling_mean"], arrays["sampling_cov"])
        best = data.get("best_reward")
        self.best_reward = -np.inf if best is None else float(best)


#: Registry of built-in strategies; ``"nreps"`` is the paper's other spelling of nDREPS. ``cmaes`` needs
#: the ``cma`` package (the ``baselines`` extra), imported only when a CMA-ES strategy is built.
STRATEGIES: dict[str, type[Strategy]] = {
    "reps": REPS,
    "ndreps": NDREPS,
    "nreps": NDREPS,
    "dreps": DREPS,
    "cmaes": CMAES,
    "random": RandomSearch,
}


def make_strategy(
    name: str, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any
) -> Strategy:
    """Build a registered strategy by name: ``"reps"``, ``"ndreps"``/``"nreps"``, ``"dreps"``, ``"cmaes"``,
    ``"random"``."""
    key = str(name).lower()
    if key not in STRATEGIES:
        raise ValueError(f"unknown strategy name {name!r}; choose from {sorted(STRATEGIES)}")
    return STRATEGIES[key](mean, cov, seed=seed, **params)
