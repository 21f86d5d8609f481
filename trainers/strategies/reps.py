"""REPS as an ask/tell strategy (pycma's shape), with sample reuse, the KL guard and a stop test.

A strategy keeps the policy, its random generator and the FIFO buffer of reused rollouts; the maths is
in :mod:`dreps_gym`. Reused samples come from earlier policies, so by default each update weights them
with the balance heuristic: the sampling density p is the mixture of the policies that drew the samples
kept, in proportion to how many of each are kept (``reuse_weighting="mixture"``). ``"none"`` treats
them as if drawn from the current policy (p = q), as plain sample reuse does.

:class:`REPS` is also the base of nDREPS and DREPS (:mod:`trainers.strategies.dreps`): they share the
buffer, the variants of the fit, the step-size path and the persistence, and replace the update.
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian, reps_weights, update_policy
from dreps_gym.adaptation import CENTRES, RATES, FitRule, advance_path, scale_within_bound
from dreps_gym.dreps import KL_TOLERANCE
from dreps_gym.gaussian import within_reach
from dreps_gym.limits import MAX_KL, MAX_POPULATION, MAX_REUSE
from dreps_gym.numerics import logsumexp_rows, mean_of
from dreps_gym.validation import check_count, check_non_negative, check_positive, check_samples
from trainers.strategies.base import Strategy, StrategyState, check_stop, largest_std
from trainers.strategies.restarts import (
    RESTART_DEFAULTS,
    RESTART_TOLFUN,
    RESTART_TOLSTD,
    TOLUPSIGMA,
    Run,
    check_population0,
    check_restart_params,
    check_run,
    optima_state,
    restore_optima,
)
from trainers.strategies.reuse import check_reuse_buffer

REUSE_WEIGHTINGS = ("mixture", "none")
#: ``variant="paper"`` reproduces the paper's algorithm exactly; ``"improved"`` is the default of nDREPS
#: and DREPS (see :mod:`dreps_gym.adaptation` and ``docs/algorithm.md`` for the ablation behind it).
VARIANTS = ("paper", "improved")
#: What each variant sets for the parameters left at None (an explicit value always wins). ``n_reuse``
#: None of the improved variant means :data:`REUSE_PER_ROLLOUT` × the batch size.
VARIANT_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {
        "centre": "new", "cov_rate": "one", "step_size": "none", "covariance": "full", "n_reuse": 400,
        "noise_margin": False,
    },
    "improved": {
        "centre": "new", "cov_rate": "ess", "step_size": "csa", "covariance": "auto", "n_reuse": None,
        "noise_margin": True,
    },
}  # fmt: skip
#: ``step_size``: "none" (the covariance is what the KL-guarded fit gives) or "csa" (its scale is then
#: adapted by CMA-ES's cumulative step-size rule, inside the same KL bound: REPS._adapt_step_size).
STEP_SIZES = ("none", "csa")
#: ``covariance``: "full" (any covariance, O(D³) per factorisation), "diagonal" (D variances, O(N·D) per
#: update, at sep-CMA-ES's faster rate) or "auto": diagonal from :data:`DIAGONAL_FROM` parameters on
#: when the initial covariance is diagonal, full below.
COVARIANCES = ("full", "diagonal", "auto")
#: The dimension from which ``covariance="auto"`` is diagonal. A full covariance needs about
#: (D + 2)²/(2 n_eff) updates to adapt at CMA-ES's rank-μ rate, a diagonal one 3(D + 2)/(2 n_eff):
#: with the n_eff ≈ 10–40 of the default N and reuse, 10–40 against 2–5 updates at D = 20, 50–180 against
#: 3–10 at D = 40, 200–900 against 6–25 at D = 84. Measured (docs/algorithm.md): the full model is better
#: at D ≤ 20 (rotated BBOB problems), the diagonal one at D = 40–84 (bbob-largescale, the 60-parameter
#: bottles, the 84-parameter circle), and only the diagonal one is cheap at D = 300.
DIAGONAL_FROM = 40
#: The improved variant's reuse: this many earlier rollouts per rollout of the current batch (the
#: paper's 200 of 50; every figure of docs/benchmarks.md was measured at this ratio).
REUSE_PER_ROLLOUT = 4
#: The REPS family's stop reasons and the value each reports (its threshold, as pycma's stop dict does):
#: ``tolupsigma`` ends every run; ``tolstd`` and ``tolfun`` end a run of a restarting strategy only (a
#: strategy without restarts goes on narrowing, as the paper's algorithm does).
STOP_VALUES = {"tolstd": RESTART_TOLSTD, "tolfun": RESTART_TOLFUN, "tolupsigma": TOLUPSIGMA}
#: The runaway warning goes to the restarts' logger, where the stop tests' constants live.
LOGGER = logging.getLogger("trainers.strategies.restarts")


class REPS(Strategy):
    """Episodic REPS (``docs/theory.md``) with sample reuse and the KL guard.

    Parameters: ``epsilon`` (KL bound), ``n_reuse`` (how many earlier rollouts are kept, FIFO),
    ``reuse_weighting`` ("mixture" | "none"), ``kl_tolerance`` (the guard passes KL ≤ ε(1 + tol)),
    ``variant`` ("paper" | "improved": the presets of the next two), ``centre`` ("new": the paper's WMLE
    covariance about the new mean; "old": about the old mean) and ``cov_rate`` ("one": the fitted
    covariance; "ess": a step toward it at a rate set by the weights' effective sample size); see
    :class:`dreps_gym.adaptation.FitRule`.
    REPS is the baseline, so its default is the paper's update.

    Restarts (IPOP, :class:`trainers.strategies.restarts.Restarts`): ``restarts`` (how many, default
    0: never restart) and ``incpopsize`` (population factor per restart); ``make_strategy`` then runs
    each run as a REPS given its :class:`~trainers.strategies.restarts.Run`, ``n_reuse`` grows with the
    population, and a restart starts with an empty reuse buffer. Its stop test (:meth:`stop`):
    ``tolupsigma`` always, ``tolstd`` and ``tolfun`` in a restarting run (:data:`STOP_VALUES`).
    """

    name = "reps"
    #: Default parameter values; subclasses extend them. Keys are the accepted keyword arguments.
    defaults: ClassVar[dict[str, Any]] = {
        "epsilon": 0.5,
        "n_reuse": None,
        "reuse_weighting": "mixture",
        "kl_tolerance": KL_TOLERANCE,
        "variant": "paper",
        "centre": None,
        "cov_rate": None,
        "step_size": None,
        "covariance": None,
        **RESTART_DEFAULTS,
    }

    def __init__(
        self,
        mean: np.ndarray,
        cov: np.ndarray,
        seed: int | np.random.Generator | None = None,
        *,
        run: Run | None = None,
        **params: Any,
    ) -> None:
        """``run``: the restart controller's run this strategy is (``restarts`` > 0 needs one)."""
        super().__init__(mean, cov, seed)
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy {self.name!r}: {', '.join(unknown)}")
        self.params = self._validate({**self.defaults, **params})
        self._run = check_run(self.params, run)
        self._initial = self.policy
        self._initial_std = largest_std(self.policy.cov)
        self._run_best = np.zeros(0)  # best batch reward of each update of the run (restarting only)
        self._run_range = 0.0  # the run's first batch reward range
        if self._diagonal:
            self._policy = self._initial = diagonal_policy(self.policy, "cov")
        self._buffer_thetas = np.zeros((0, self.dim))
        self._buffer_rewards = np.zeros(0)
        self._buffer_batch = np.zeros(0, dtype=np.int64)
        self._batch_policies: dict[int, Gaussian] = {}
        self._densities: dict[int, np.ndarray] = {}  # log q_b of the kept samples, per batch policy b
        self._path = np.zeros(self.dim)  # the step-size path (step_size="csa")

    # ------------------------------------------------------------------ configuration
    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        params["epsilon"] = check_positive(params["epsilon"], "epsilon", MAX_KL)
        if params["n_reuse"] is not None:
            params["n_reuse"] = check_count(params["n_reuse"], "n_reuse", 0, MAX_REUSE)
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
        if params["covariance"] is not None and params["covariance"] not in COVARIANCES:
            raise ValueError(f"covariance must be one of {COVARIANCES} or None, got {params['covariance']!r}")
        return check_restart_params(params)

    def _setting(self, key: str) -> Any:
        """A variant-controlled parameter: its explicit value, else the variant's preset."""
        value = self.params[key]
        return VARIANT_PRESETS[self.params["variant"]][key] if value is None else value

    @property
    def fit_rule(self) -> FitRule:
        """How this strategy's weighted samples become its next policy."""
        return FitRule(self._setting("centre"), self._setting("cov_rate"))

    @property
    def _diagonal(self) -> bool:
        """Whether the policy is stored as its variances (``covariance``, :data:`DIAGONAL_FROM`)."""
        if self._policy.is_diagonal:
            return True
        model = self._setting("covariance")
        if model == "auto":
            return self.dim >= DIAGONAL_FROM and _is_diagonal(self.policy.cov)
        return model == "diagonal"

    def _n_reuse(self, batch: int) -> int:
        """How many earlier rollouts are kept after a batch of ``batch``: ``n_reuse`` (grown with the
        population after restarts), or :data:`REUSE_PER_ROLLOUT` × the batch when it is None."""
        n_reuse = self._setting("n_reuse")
        if n_reuse is None:
            return min(REUSE_PER_ROLLOUT * batch, MAX_REUSE)
        return n_reuse if self._run is None else self._run.grown(n_reuse, MAX_REUSE)

    # ------------------------------------------------------------------ ask / tell
    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Update from rollouts drawn from the current policy; returns the update's info dict."""
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        if self._stopped:
            return self._stopped_info(rewards)
        info = self._tell(thetas, rewards)
        reasons = self._converged(rewards)
        if reasons:
            self._halt(reasons)
        info.update(stop=dict(reasons), stopped=self._stopped, popsize=len(rewards))
        return info

    # ------------------------------------------------------------------ the stop test
    def _converged(self, rewards: np.ndarray) -> dict[str, Any]:
        """The reasons the run ends after this update (``{}`` while it goes on).

        ``tolupsigma``: see :meth:`_ran_away`. In a restarting run also ``tolstd``: largest std <
        :data:`RESTART_TOLSTD` × the initial one; ``tolfun``: the best batch reward improved by less
        than :data:`RESTART_TOLFUN` × the run's first batch reward range over the last
        ``k = 10 + ⌈30 D / N⌉`` updates.
        """
        if self._run is None:
            return self._reasons("tolupsigma") if self._ran_away() else {}
        if not self._run_best.size:
            spread = float(rewards.max() - rewards.min())
            self._run_range = spread if np.isfinite(spread) and spread > 0.0 else 1.0
        self._run_best = np.append(self._run_best, float(rewards.max()))
        if self._ran_away():
            return self._reasons("tolupsigma")
        if self.policy.largest_std < RESTART_TOLSTD * self._initial_std:
            return self._reasons("tolstd")
        k = 10 + int(np.ceil(30.0 * self.dim / rewards.size))
        if self._run_best.size > k:
            before, recent = self._run_best[:-k].max(), self._run_best[-k:].max()
            if recent - before < RESTART_TOLFUN * self._run_range:
                return self._reasons("tolfun")
        return {}

    @staticmethod
    def _reasons(reason: str) -> dict[str, Any]:
        return {reason: STOP_VALUES[reason]}

    def _ran_away(self) -> bool:
        """True when the largest std exceeds :data:`TOLUPSIGMA` × the initial one (pycma's ``tolupsigma``):
        the step size grows without end, which only an unbounded reward makes it do. The trace bounds
        the largest eigenvalue from above, so the eigenvalues are computed only near the cap."""
        limit = TOLUPSIGMA * self._initial_std
        if float(self.policy.variances.sum()) <= limit * limit:
            return False
        return self.policy.largest_std > limit

    def _halt(self, reasons: dict[str, Any]) -> None:
        """End the run: the distribution stays final and ``tell`` changes nothing. A runaway that no
        restart follows is worth a warning: the policy it leaves is the widest one of the run."""
        self._stopped, self._stop = True, reasons
        if "tolupsigma" in reasons and (self._run is None or self._run.index >= self.params["restarts"]):
            LOGGER.warning(
                "%s stopped after %d updates (tolupsigma): the largest std is %.3g times the initial one; "
                "the policy is kept as it is (finite and positive definite)",
                self.name, self.n_updates, self.policy.largest_std / self._initial_std,
            )  # fmt: skip

    def _stopped_info(self, rewards: np.ndarray) -> dict[str, Any]:
        """The info of a ``tell`` after the strategy has stopped: the batch only, nothing learnt."""
        return {
            "kl": 0.0,
            "entropy": self.policy.entropy(),
            "guard": "none",
            "reward_mean": mean_of(rewards),
            "reward_max": float(rewards.max()),
            "stop": {},
            "stopped": True,
            "popsize": len(rewards),
        }

    def _tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        batch_id = self.n_updates
        self._batch_policies[batch_id] = self.policy
        all_thetas = np.concatenate([self._buffer_thetas, thetas])
        all_rewards = np.concatenate([self._buffer_rewards, rewards])
        all_batches = np.concatenate([self._buffer_batch, np.full(len(rewards), batch_id)])
        densities = self._log_densities(all_thetas, len(rewards), batch_id)
        # a row too far from the policy for float64 is refused naming thetas, not as a bad log_policy
        densities[batch_id] = within_reach(self.policy, all_thetas, densities[batch_id])
        log_sampling = self._log_sampling(all_batches, densities)
        new_policy, info = self._update(all_thetas, all_rewards, log_sampling, densities[batch_id])
        if self._setting("step_size") == "csa":
            new_policy = self._adapt_step_size(thetas, rewards, info, new_policy)
        self._policy = new_policy
        self.n_updates += 1
        self._keep_recent(all_thetas, all_rewards, all_batches, len(rewards), densities)
        info.update(
            n_samples=len(all_rewards),
            reward_mean=mean_of(rewards),
            reward_max=float(rewards.max()),
        )
        return info

    def _update(
        self, thetas: np.ndarray, rewards: np.ndarray, log_sampling: np.ndarray, log_policy: np.ndarray
    ) -> tuple[Gaussian, dict[str, Any]]:
        return update_policy(
            thetas,
            rewards,
            self.policy,
            epsilon=self.params["epsilon"],
            log_sampling=log_sampling,
            kl_tolerance=self.params["kl_tolerance"],
            fit_rule=self.fit_rule,
            log_policy=log_policy,
        )

    def _adapt_step_size(
        self, thetas: np.ndarray, rewards: np.ndarray, info: dict[str, Any], new_policy: Gaussian
    ) -> Gaussian:
        """Scale the updated covariance by CMA-ES's cumulative step-size rule, inside the KL bound.

        Why: REPS' covariance only ever follows the weighted samples, which on a slope keep the spread
        they were drawn with and near an optimum shrink it, so the distribution cannot widen to take
        longer steps and, narrowed too early, crawls or freezes (the N-D eq. 12 and BBOB runs in
        ``docs/algorithm.md``).
        The path of the weighted mean's moves (:func:`dreps_gym.adaptation.advance_path`) says which:
        consecutive moves that agree widen the distribution, moves that cancel narrow it. The step is
        the mean move of plain REPS' weights on the **fresh batch** ``thetas`` alone, before the guard
        shortens it. Not the update's own weights: reused rollouts come from earlier, wider policies,
        and their importance-weighted mean varies more than Σ/n_eff, so a path fed with it reads
        "consistent moves" from noise and widens the distribution without end (a 100-D sphere: mean
        std 1 → 5 while the mean got worse; the 84-parameter circle: std 1 → 3, cost above the
        demonstration's); nor DREPS' weights, whose clusters steer the same way update after update
        (with them DREPS kept widening after it had passed the bottles: 30/50 solved against 50/50).
        The path is to measure the reward landscape, and REPS' weights on fresh samples are the
        rewards' own verdict, N(0, I) after whitening when they carry no information. The scaled
        policy is kept only as far as KL(new ‖ old) ≤ ε(1 + tol) still holds
        (:func:`dreps_gym.adaptation.scale_within_bound`), so the guarantee is the KL guard's.
        Reported as ``info["step_size_factor"]`` (the variance factor applied).
        """
        old = self.policy
        weights = reps_weights(rewards, self.params["epsilon"])[0]
        n_eff = 1.0 / float(weights @ weights)
        self._path, log_factor = advance_path(self._path, weights @ thetas - old.mean, old, n_eff)
        bound = self.params["epsilon"] * (1.0 + self.params["kl_tolerance"])
        scaled, factor, kl = scale_within_bound(old, new_policy, log_factor, bound, float(info["kl"]))
        info.update(step_size_factor=factor, kl=kl, entropy=scaled.entropy())
        return scaled

    def _log_densities(self, thetas: np.ndarray, fresh: int, batch_id: int) -> dict[int, np.ndarray]:
        """log q_b(θ_k) of every kept and fresh sample under each live batch policy b (only the current
        policy's with ``reuse_weighting="none"``).

        The kept samples' densities under the older policies do not change, so they are cached
        (:attr:`_densities`) and only the ``fresh`` rows are evaluated under those: per update
        N·(B − 1) + (N + n_reuse) rows instead of B·(N + n_reuse) (B ≤ 5 live batches at the default
        reuse), the difference between 0.5 and 1.5 ms of a D = 20 update.
        """
        wanted = (batch_id,) if self.params["reuse_weighting"] == "none" else tuple(self._batch_policies)
        kept = len(thetas) - fresh
        densities = {}
        for i in wanted:
            policy, cached = self._batch_policies[i], self._densities.get(i)
            if cached is not None and cached.size == kept:
                densities[i] = np.concatenate([cached, policy.logpdf(thetas[kept:])])
            else:
                densities[i] = policy.logpdf(thetas)
        return densities

    def _log_sampling(self, batches: np.ndarray, densities: dict[int, np.ndarray]) -> np.ndarray:
        """log p(θ_k): the balance-heuristic mixture of the policies that drew the kept samples."""
        if self.params["reuse_weighting"] == "none":
            return densities[int(batches[-1])]
        ids, counts = np.unique(batches, return_counts=True)
        log_terms = np.column_stack([densities[int(i)] for i in ids])
        return logsumexp_rows(log_terms + np.log(counts / counts.sum()))

    def _keep_recent(
        self,
        thetas: np.ndarray,
        rewards: np.ndarray,
        batches: np.ndarray,
        batch: int,
        densities: dict[int, np.ndarray],
    ) -> None:
        keep = self._n_reuse(batch)
        start = max(0, len(rewards) - keep)
        self._buffer_thetas, self._buffer_rewards = thetas[start:], rewards[start:]
        self._buffer_batch = batches[start:]
        live = set(np.unique(self._buffer_batch).tolist())
        self._batch_policies = {k: v for k, v in self._batch_policies.items() if k in live}
        self._densities = {k: v[start:] for k, v in densities.items() if k in live}

    # ------------------------------------------------------------------ persistence
    def _check_reach(self) -> None:
        """The kept samples have a finite log-density under the policy and under every batch policy:
        ``tell`` weights them by those densities, and a sample too far for float64 (a mean or a sample
        moved to 1e308 in a file) would only be refused there, or saved as an infinite density."""
        if not self._buffer_thetas.size:
            return
        policies = {"strategy.mean / strategy.cov": self.policy}
        batches = enumerate(self._batch_policies.values())
        policies.update({f"strategy.batch_means[{k}]": g for k, g in batches})
        for field, policy in policies.items():
            if not np.all(np.isfinite(policy.logpdf(self._buffer_thetas))):
                raise ValueError(
                    f"strategy.buffer_thetas: kept samples lie too far from the policy of {field} for "
                    "float64 (their log-density under it is -inf)"
                )

    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        ids = sorted(self._batch_policies)
        data.update(
            params=self.params, batch_ids=ids, diagonal=self.policy.is_diagonal, initial_std=self._initial_std
        )
        if self._stopped and self._run is None:
            data.update(stopped=True, stop=self._stop)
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
        if ids and all(i in self._densities for i in ids):  # resumes with the very same numbers
            arrays["buffer_log_densities"] = np.column_stack([self._densities[i] for i in ids])
        if self._run is not None:
            restart_data, restart_arrays = self._restart_state(self._run)
            data["restart"] = restart_data
            arrays.update(restart_arrays)
        return data, arrays

    def _restart_state(self, run: Run) -> StrategyState:
        """The run's part of the saved state (a restarting strategy's only)."""
        optima_data, optima_arrays = optima_state(run.optima, self.dim)
        data = {
            "restart": run.index,
            "stopped": self._stopped,
            "stop": self._stop,
            "population0": run.population0,
            "run_range": self._run_range,
            **optima_data,
        }
        arrays = {
            "initial_mean": self._initial.mean,
            "initial_cov": self._initial.cov,
            "run_best": self._run_best,
            **optima_arrays,
        }
        return data, arrays

    def _set_restart_state(self, run: Run, state: Any, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`_restart_state` saved (a file's ``stop`` from before the stop dicts is a
        reason's name, or "")."""
        if not isinstance(state, dict):
            raise ValueError("strategy state: 'restart' must be a mapping")
        self._initial = Gaussian(arrays["initial_mean"], arrays["initial_cov"])
        self._initial_std = largest_std(self._initial.cov)
        run.index = check_count(state["restart"], "restart.restart", 0, self.params["restarts"])
        if not isinstance(state["stopped"], bool):
            raise ValueError(f"restart.stopped must be true or false, got {state['stopped']!r}")
        self._stopped = state["stopped"]
        self._stop = check_stop(state.get("stop"), "restart.stop", STOP_VALUES)
        run.population0 = check_population0(state.get("population0"), "restart.population0")
        self._run_range = check_non_negative(state["run_range"], "restart.run_range")
        self._run_best = np.asarray(arrays["run_best"], dtype=np.float64).reshape(-1)
        optima = restore_optima(
            state["optima_rewards"], arrays, self.dim, run.index + 1, "restart.optima_rewards"
        )
        run.optima[:] = optima

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        # A state saved before ``variant`` existed was trained with the paper's algorithm, one saved
        # before ``step_size`` existed without step-size adaptation: resume each as it was trained.
        older = {"variant": "paper", "step_size": "none"}
        built = self.params["restarts"]
        self.params = self._validate({**self.defaults, **older, **data["params"]})
        if bool(self.params["restarts"]) != bool(built):  # the arrays saved depend on it
            raise ValueError(
                f"strategy.state.params.restarts: {self.params['restarts']}, but the strategy was built "
                f"with restarts={built} (strategy.params)"
            )
        path = np.asarray(arrays.get("step_size_path", np.zeros(self.dim)), dtype=np.float64)
        if path.shape != (self.dim,) or not np.all(np.isfinite(path)):
            raise ValueError(f"strategy state: step_size_path must be {self.dim} finite numbers")
        self._path = path
        self._buffer_thetas = np.asarray(arrays["buffer_thetas"], dtype=np.float64).reshape(-1, self.dim)
        self._buffer_rewards = np.asarray(arrays["buffer_rewards"], dtype=np.float64)
        self._buffer_batch = np.asarray(arrays["buffer_batch"], dtype=np.int64)
        state = data.get("restart")
        if self._run is not None and state is not None:
            self._set_restart_state(self._run, state, arrays)
        check_reuse_buffer(
            self._buffer_thetas, self._buffer_rewards, self._buffer_batch, data["batch_ids"],
            len(arrays["batch_means"]), self.n_updates, self._n_reuse(MAX_POPULATION),
        )  # fmt: skip
        self._batch_policies = {
            int(i): Gaussian(m, c)
            for i, m, c in zip(data["batch_ids"], arrays["batch_means"], arrays["batch_covs"], strict=True)
        }
        self._check_reach()
        self._densities = {}
        densities = arrays.get("buffer_log_densities")
        if densities is not None:
            densities = np.asarray(densities, dtype=np.float64)
            if densities.shape != (self._buffer_rewards.size, len(self._batch_policies)):
                raise ValueError("strategy state: buffer_log_densities must have one row per kept sample")
            if not np.all(np.isfinite(densities)):
                raise ValueError("strategy state: buffer_log_densities must be finite")
            self._densities = dict(zip(sorted(self._batch_policies), densities.T.copy(), strict=True))
        if data.get("stopped") is True and self._run is None:
            self._stopped = True
            self._stop = check_stop(data.get("stop"), "strategy.stop", STOP_VALUES)
        if "initial_std" in data:  # the step-size cap's reference (files from before it: the constructor's)
            self._initial_std = check_positive(data["initial_std"], "strategy.initial_std")
        if data.get("diagonal") is True:  # files store covariances; the model is diagonal again
            self._policy = diagonal_policy(self.policy, "strategy.cov")
            self._batch_policies = {
                i: diagonal_policy(g, "strategy.batch_covs") for i, g in self._batch_policies.items()
            }
        state = data.get("restart")
        if self._run is None or state is None:
            return
        self._set_restart_state(self._run, state, arrays)
        if self.policy.is_diagonal:
            self._initial = diagonal_policy(self._initial, "strategy.initial_cov")


def _is_diagonal(cov: np.ndarray) -> bool:
    """True when every off-diagonal entry of ``cov`` is exactly zero."""
    return not np.any(cov - np.diag(np.diagonal(cov)))


def diagonal_policy(policy: Gaussian, field: str) -> Gaussian:
    """``policy`` stored as its variances; a ``ValueError`` naming ``field`` if it has correlations."""
    if policy.is_diagonal:
        return policy
    if not _is_diagonal(policy.cov):
        raise ValueError(f"{field}: a diagonal covariance model needs a diagonal covariance")
    return Gaussian.diagonal(policy.mean, np.diagonal(policy.cov).copy())
