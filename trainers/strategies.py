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

from dreps_gym import Gaussian, cluster_samples, reps_weights, update_policy
from dreps_gym.adaptation import CENTRES, RATES, FitRule, advance_path, scale_within_bound
from dreps_gym.dreps import KL_TOLERANCE, MAX_BACKTRACKS, split_nu_min
from dreps_gym.numerics import logsumexp_rows, mean_of
from dreps_gym.validation import (
    check_count,
    check_fraction,
    check_non_negative,
    check_positive,
    check_samples,
)
from trainers.base_strategy import Strategy, StrategyState, check_population, largest_std
from trainers.cmaes import CMAES

REUSE_WEIGHTINGS = ("mixture", "none")
#: ``variant="paper"`` reproduces the paper's algorithm exactly; ``"improved"`` is issue 12's default
#: (see :mod:`dreps_gym.adaptation` and ``docs/algorithm.md`` for the ablation behind it).
VARIANTS = ("paper", "improved")
#: What each variant sets for the parameters left at None (an explicit value always wins).
VARIANT_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"centre": "new", "cov_rate": "one", "step_size": "none"},
    "improved": {"centre": "new", "cov_rate": "ess", "step_size": "csa"},
}
#: ``step_size``: "none" (the covariance is what the KL-guarded fit gives) or "csa" (its scale is then
#: adapted by CMA-ES's cumulative step-size rule, inside the same KL bound: REPS._adapt_step_size).
STEP_SIZES = ("none", "csa")
#: A restarting run has converged when its largest std is below this fraction of the initial largest
#: std. The harness ends a run as collapsed at 1e-8 (``trainers.benchmark.COLLAPSE_RATIO``), so a
#: restart must fire long before; at 1e-3 a run on a quadratic basin is already within ~1e-6 of the
#: initial reward gap, finer than the 0.1 % target, and the steps below that only polish one optimum.
RESTART_TOLSTD = 1e-3
#: ... or when the best batch reward improved by less than this fraction of the run's first batch reward
#: range over the last ``k = 10 + ⌈30 D / N⌉`` updates (pycma's tolfun/tolflatfitness history length;
#: the strategy never sees the mean's reward, only the batches').
RESTART_TOLFUN = 1e-9


class REPS(Strategy):
    """Episodic REPS (DESIGN §4) with sample reuse and the KL guard.

    Parameters: ``epsilon`` (KL bound), ``n_reuse`` (how many earlier rollouts are kept, FIFO),
    ``reuse_weighting`` ("mixture" | "none"), ``kl_tolerance`` (the guard passes KL ≤ ε(1 + tol)),
    ``variant`` ("paper" | "improved": the presets of the next two), ``centre`` ("new": the paper's WMLE
    covariance about the new mean; "old": about the old mean) and ``cov_rate`` ("one": the fitted
    covariance; "ess": a step toward it at a rate set by the weights' effective sample size); see
    :class:`dreps_gym.adaptation.FitRule`.
    REPS is the baseline, so its default is the paper's update.

    Restarts (IPOP, the shape of :class:`trainers.cmaes.CMAES`): ``restarts`` (how many, default 0: never
    restart, today's behaviour bit for bit) and ``incpopsize`` (population factor per restart). With
    restarts, a run has converged when its largest std is below :data:`RESTART_TOLSTD` × the initial one
    or its best batch reward stagnated (:data:`RESTART_TOLFUN`); it then restarts from the initial
    distribution with the population ``N₀ · incpopsize^k`` (:attr:`batch_size`; N₀ is the first ask's
    n) and ``n_reuse`` scaled alike, with an empty reuse buffer. With no restarts left it has
    :attr:`stopped`: later batches are drawn from the final policy and ``tell`` changes nothing. As for
    pycma-IPOP, :attr:`mean` is the current run's mean (a restart moves it back to the initial mean); the
    converged optima are kept in :attr:`optima`.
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
        "step_size": None,
        "restarts": 0,
        "incpopsize": 2.0,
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
        self._path = np.zeros(self.dim)  # the step-size path (step_size="csa")
        # restart state (unused while restarts = 0)
        self._initial = self.policy
        self._initial_std = largest_std(self.policy.cov)
        self._restart = 0
        self._stopped = False
        self._stop = ""
        self._population0: int | None = None
        self._run_best = np.zeros(0)  # best batch reward of each update of the current run
        self._run_range = 0.0  # the current run's first batch reward range
        self._optima: list[tuple[Gaussian, float]] = []  # converged (policy, last batch mean reward)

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
        if params["step_size"] is not None and params["step_size"] not in STEP_SIZES:
            raise ValueError(f"step_size must be one of {STEP_SIZES} or None, got {params['step_size']!r}")
        if params["cov_rate"] is not None and params["cov_rate"] not in RATES:
            raise ValueError(f"cov_rate must be one of {RATES} or None, got {params['cov_rate']!r}")
        params["restarts"] = check_count(params["restarts"], "restarts")
        incpopsize = params["incpopsize"]
        if isinstance(incpopsize, bool) or not isinstance(incpopsize, (int, float)) or not incpopsize >= 1:
            raise ValueError(f"incpopsize must be a number >= 1, got {incpopsize!r}")
        params["incpopsize"] = float(incpopsize)
        return params

    def _setting(self, key: str) -> Any:
        """A variant-controlled parameter: its explicit value, else the variant's preset."""
        value = self.params[key]
        return VARIANT_PRESETS[self.params["variant"]][key] if value is None else value

    @property
    def fit_rule(self) -> FitRule:
        """How this strategy's weighted samples become its next policy."""
        return FitRule(self._setting("centre"), self._setting("cov_rate"))

    # ------------------------------------------------------------------ restarts
    @property
    def batch_size(self) -> int | None:
        """The population to ask for next: None (the caller's choice) without restarts or before the
        first ask, else ``N₀ · incpopsize^k`` after k restarts (N₀: the first ask's n)."""
        if self.params["restarts"] == 0 or self._population0 is None:
            return None
        return max(1, self._grown(self._population0))

    @property
    def _n_reuse(self) -> int:
        """How many earlier rollouts are kept: ``n_reuse``, grown with the population after restarts."""
        return self._grown(self.params["n_reuse"])

    def _grown(self, value: int) -> int:
        """``value`` × incpopsize per restart done: IPOP's growth of the population and of the reuse."""
        return int(value * self.params["incpopsize"] ** self._restart)

    @property
    def optima(self) -> list[tuple[Gaussian, float]]:
        """Each converged run's final policy and its last batch's mean reward, oldest first."""
        return list(self._optima)

    def ask(self, n: int) -> np.ndarray:
        """Draw ``n`` parameter vectors from the current policy (with restarts, the first n is N₀)."""
        if self.params["restarts"] and self._population0 is None:
            self._population0 = check_population(n)
        return super().ask(n)

    def _converged(self, rewards: np.ndarray) -> str:
        """The stop reason of the current run ("" while it goes on): ``tolstd`` or ``tolfun``.

        ``tolstd``: largest std < :data:`RESTART_TOLSTD` × initial. ``tolfun``: the best batch reward
        improved by less than :data:`RESTART_TOLFUN` × the run's first batch reward range over the last
        ``k = 10 + ⌈30 D / N⌉`` updates.
        """
        if not self._run_best.size:
            spread = float(rewards.max() - rewards.min())
            self._run_range = spread if np.isfinite(spread) and spread > 0.0 else 1.0
        self._run_best = np.append(self._run_best, float(rewards.max()))
        if largest_std(self.policy.cov) < RESTART_TOLSTD * self._initial_std:
            return "tolstd"
        k = 10 + int(np.ceil(30.0 * self.dim / rewards.size))
        if self._run_best.size > k:
            before, recent = self._run_best[:-k].max(), self._run_best[-k:].max()
            if recent - before < RESTART_TOLFUN * self._run_range:
                return "tolfun"
        return ""

    def _after_tell(self, rewards: np.ndarray) -> str:
        """With restarts: test convergence; restart (IPOP) while restarts are left, else stop."""
        reason = self._converged(rewards)
        if not reason:
            return ""
        self._stop = reason
        self._optima.append((self.policy, mean_of(rewards)))
        if self._restart >= self.params["restarts"]:
            self._stopped = True
            return reason
        self._restart += 1
        self._policy = self._initial
        self._buffer_thetas, self._buffer_rewards = np.zeros((0, self.dim)), np.zeros(0)
        self._buffer_batch = np.zeros(0, dtype=np.int64)
        self._batch_policies = {}
        self._path = np.zeros(self.dim)
        self._run_best, self._run_range = np.zeros(0), 0.0
        return reason

    # ------------------------------------------------------------------ ask / tell
    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Update from rollouts drawn from the current policy; returns the update's info dict."""
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        if self.params["restarts"]:
            return self._tell_restarting(thetas, rewards)
        return self._tell(thetas, rewards)

    def _tell_restarting(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """:meth:`_tell`, then the restart test; a stopped strategy only reports the batch."""
        restart, popsize = self._restart, len(rewards)
        if self._stopped:
            info: dict[str, Any] = {
                "kl": 0.0,
                "entropy": self.policy.entropy(),
                "guard": "none",
                "reward_mean": mean_of(rewards),
                "reward_max": float(rewards.max()),
            }
            reason = ""
        else:
            info = self._tell(thetas, rewards)
            reason = self._after_tell(rewards)
        info.update(
            stop=reason, stopped=self._stopped, restart=self._restart, restarted=self._restart > restart,
            popsize=popsize, n_optima=len(self._optima),
        )  # fmt: skip
        return info

    def _tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        batch_id = self.n_updates
        self._batch_policies[batch_id] = self.policy
        all_thetas = np.concatenate([self._buffer_thetas, thetas])
        all_rewards = np.concatenate([self._buffer_rewards, rewards])
        all_batches = np.concatenate([self._buffer_batch, np.full(len(rewards), batch_id)])
        log_sampling = self._log_sampling(all_thetas, all_batches)
        new_policy, info = self._update(all_thetas, all_rewards, log_sampling)
        if self._setting("step_size") == "csa":
            weights = self._path_weights(all_rewards, log_sampling, all_thetas, info)
            new_policy = self._adapt_step_size(all_thetas, weights, info, new_policy)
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

    def _path_weights(
        self, rewards: np.ndarray, log_sampling: np.ndarray, thetas: np.ndarray, info: dict[str, Any]
    ) -> np.ndarray:
        """The weights whose mean move the step-size path follows: REPS' own (DREPS overrides this)."""
        return np.asarray(info["weights"], dtype=np.float64)

    def _adapt_step_size(
        self, thetas: np.ndarray, weights: np.ndarray, info: dict[str, Any], new_policy: Gaussian
    ) -> Gaussian:
        """Scale the updated covariance by CMA-ES's cumulative step-size rule, inside the KL bound.

        Why: REPS' covariance only ever follows the weighted samples, which on a slope keep the spread
        they were drawn with and near an optimum shrink it, so the distribution cannot widen to take
        longer steps and, narrowed too early, crawls or freezes (the N-D eq. 12 and BBOB runs of issue 12).
        The path of the weighted mean's moves (:func:`dreps_gym.adaptation.advance_path`) says which:
        consecutive moves that agree widen the distribution, moves that cancel narrow it. The step is
        the mean move of ``weights`` (:meth:`_path_weights`) before the guard shortens it. The
        scaled policy is kept only as far as KL(new ‖ old) ≤ ε(1 + tol) still holds
        (:func:`dreps_gym.adaptation.scale_within_bound`), so the guarantee is the KL guard's.
        Reported as ``info["step_size_factor"]`` (the variance factor applied).
        """
        old = self.policy
        n_eff = 1.0 / float(weights @ weights)
        self._path, log_factor = advance_path(self._path, weights @ thetas - old.mean, old, n_eff)
        bound = self.params["epsilon"] * (1.0 + self.params["kl_tolerance"])
        scaled, factor, kl = scale_within_bound(old, new_policy, log_factor, bound, float(info["kl"]))
        info.update(step_size_factor=factor, kl=kl, entropy=scaled.entropy())
        return scaled

    def _log_sampling(self, thetas: np.ndarray, batches: np.ndarray) -> np.ndarray:
        """log p(θ_k): the balance-heuristic mixture of the policies that drew the kept samples."""
        if self.params["reuse_weighting"] == "none":
            return self.policy.logpdf(thetas)
        ids, counts = np.unique(batches, return_counts=True)
        log_terms = np.column_stack([self._batch_policies[int(i)].logpdf(thetas) for i in ids])
        return logsumexp_rows(log_terms + np.log(counts / counts.sum()))

    def _keep_recent(self, thetas: np.ndarray, rewards: np.ndarray, batches: np.ndarray) -> None:
        keep = self._n_reuse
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
            step_size_path=self._path,
            buffer_thetas=self._buffer_thetas,
            buffer_rewards=self._buffer_rewards,
            buffer_batch=self._buffer_batch,
            batch_means=np.array([self._batch_policies[i].mean for i in ids]).reshape(len(ids), self.dim),
            batch_covs=np.array([self._batch_policies[i].cov for i in ids]).reshape(
                len(ids), self.dim, self.dim
            ),
        )
        if self.params["restarts"]:
            data["restart"] = {
                "restart": self._restart,
                "stopped": self._stopped,
                "stop": self._stop,
                "population0": self._population0,
                "run_range": self._run_range,
                "optima_rewards": [r for _, r in self._optima],
            }
            arrays.update(
                initial_mean=self._initial.mean,
                initial_cov=self._initial.cov,
                run_best=self._run_best,
                optima_means=np.array([g.mean for g, _ in self._optima]).reshape(-1, self.dim),
                optima_covs=np.array([g.cov for g, _ in self._optima]).reshape(-1, self.dim, self.dim),
            )
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        # A state saved before ``variant`` existed was trained with the paper's algorithm, one saved
        # before ``step_size`` existed without step-size adaptation: resume each as it was trained.
        older = {"variant": "paper", "step_size": "none"}
        self.params = self._validate({**self.defaults, **older, **data["params"]})
        path = np.asarray(arrays.get("step_size_path", np.zeros(self.dim)), dtype=np.float64)
        if path.shape != (self.dim,) or not np.all(np.isfinite(path)):
            raise ValueError(f"strategy state: step_size_path must be {self.dim} finite numbers")
        self._path = path
        self._buffer_thetas = np.asarray(arrays["buffer_thetas"], dtype=np.float64).reshape(-1, self.dim)
        self._buffer_rewards = np.asarray(arrays["buffer_rewards"], dtype=np.float64)
        self._buffer_batch = np.asarray(arrays["buffer_batch"], dtype=np.int64)
        self._batch_policies = {
            int(i): Gaussian(m, c)
            for i, m, c in zip(data["batch_ids"], arrays["batch_means"], arrays["batch_covs"], strict=True)
        }
        state = data.get("restart")
        if not self.params["restarts"] or state is None:
            return
        if not isinstance(state, dict):
            raise ValueError("strategy state: 'restart' must be a mapping")
        self._initial = Gaussian(arrays["initial_mean"], arrays["initial_cov"])
        self._initial_std = largest_std(self._initial.cov)
        self._restart = check_count(state["restart"], "restart.restart")
        self._stopped = bool(state["stopped"])
        self._stop = str(state.get("stop", ""))
        population0 = state.get("population0")
        self._population0 = None if population0 is None else check_count(population0, "population0", 1)
        self._run_range = float(state["run_range"])
        self._run_best = np.asarray(arrays["run_best"], dtype=np.float64).reshape(-1)
        means = np.asarray(arrays["optima_means"], dtype=np.float64).reshape(-1, self.dim)
        covs = np.asarray(arrays["optima_covs"], dtype=np.float64).reshape(-1, self.dim, self.dim)
        self._optima = [
            (Gaussian(m, c), float(r)) for m, c, r in zip(means, covs, state["optima_rewards"], strict=True)
        ]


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

    With ``restarts`` (see :class:`REPS`), ``restart_memory`` (True: all, an int: the most recent that
    many, False/0: none) keeps each converged optimum as a repulsive Gaussian in every later update, on
    top of that update's own clusters: the next runs are pushed, within the same KL-bounded dual
    (KL(π ‖ g) ≥ ξ, ν ≥ ν_min), away from the basins already found. See :meth:`memory_repulsors` for
    its covariance (``memory_scale``) and its floor (``memory_nu_min``). Off by default: measured, it
    did not beat restarts without memory (see ``docs/algorithm.md``).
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
        "restart_memory": False,
        "memory_scale": 0.5,
        "memory_nu_min": None,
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
        if not isinstance(params["restart_memory"], bool):
            params["restart_memory"] = check_count(params["restart_memory"], "restart_memory")
        params["memory_scale"] = check_positive(params["memory_scale"], "memory_scale")
        if params["memory_nu_min"] is not None:
            params["memory_nu_min"] = check_non_negative(params["memory_nu_min"], "memory_nu_min")
        return params

    def _path_weights(
        self, rewards: np.ndarray, log_sampling: np.ndarray, thetas: np.ndarray, info: dict[str, Any]
    ) -> np.ndarray:
        """Plain REPS' weights on the same samples, not the update's own.

        The update's weights carry the clusters' push and pull, a deliberate steering that repeats from
        update to update and so reads as a slope to the path: with them, DREPS kept widening after it
        had passed the bottles (50-seed compare at the paper's settings: 30/50 solved, against 50/50
        with REPS' weights) and nDREPS did not settle on the 2-D task. The path is to measure the reward
        landscape, and REPS' weights are the rewards' own verdict under the same KL bound.
        """
        log_ratio = self.policy.logpdf(thetas) - log_sampling
        return reps_weights(rewards, self.params["epsilon"], log_ratio)[0]

    def memory_repulsors(self) -> list[Gaussian]:
        """The converged optima kept as repulsors: ``N(μ*, memory_scale² · Σ₀)``, Σ₀ the initial cov.

        Why not the converged policy's own covariance: it is ≤ 1e-3 of the initial std, so KL(π ‖ g)
        is huge for any π of a new run (the constraint KL ≥ ξ is trivially true) and its whitened
        precision (~1e6) makes the normalisability margin (:func:`dreps_gym.dreps.curvature_row`) cap ν
        at ~0: such a repulsor does nothing. A multiple of Σ₀ is what a restarted π = N(μ₀, Σ₀) can
        feel: at scale 1 its whitened precision is I (ν ≤ η allowed) and KL(π ‖ g) = ½|μ₀ − μ*|²/σ₀²
        binds near it; at 0.5 the precision is 4I (ν ≤ ~0.03 η at the restart, more as π narrows).
        Measured (BBOB f15–f24, D = 2 and 5, 15 instances; rastrigin/schwefel 2-D, 40 seeds; see
        docs/algorithm.md) 0.5 beat 0.25, 1 and 2 at the 0.1 % target, hence the
        default, but no scale beat restarts *without* memory: ``restart_memory`` is off by default.

        Their floor: the memory repulsors share ``memory_nu_min`` (None: ``nu_min``) equally among
        themselves, on top of the update's own clusters' ``nu_min`` (they carry no batch mean reward for
        the paper's 1/sqrt|R̄| split). With ``memory_nu_min=0`` only KL(π ‖ g) ≥ ξ acts.
        """
        keep = self.params["restart_memory"]
        count = len(self._optima) if keep is True else int(keep)
        if not count:
            return []
        cov = self.params["memory_scale"] ** 2 * self._initial.cov
        return [Gaussian(g.mean, cov) for g, _ in self._optima[-count:]]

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
        memory = self.memory_repulsors() if p["restarts"] else []
        nu_min: float | np.ndarray = p["nu_min"]
        if memory:
            floor = split_nu_min(p["nu_min"], low, p["nu_split"])
            total = p["nu_min"] if p["memory_nu_min"] is None else p["memory_nu_min"]
            nu_min = np.concatenate([floor, np.full(len(memory), total / len(memory))])
        new_policy, info = update_policy(
            thetas,
            rewards,
            self.policy,
            low=[*low, *memory],
            high=high,
            epsilon=p["epsilon"],
            xi=p["xi"],
            chi=p["chi"],
            nu_min=nu_min,
            log_sampling=log_sampling,
            nu_split=p["nu_split"],
            kl_tolerance=p["kl_tolerance"],
            max_backtracks=p["max_backtracks"],
            fit_rule=self.fit_rule,
        )
        info["clusters_low"] = [(g.mean, g.cov) for g in low]
        info["clusters_high"] = [(g.mean, g.cov) for g in high]
        if p["restarts"]:
            info["clusters_memory"] = [(g.mean, g.cov) for g in memory]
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
