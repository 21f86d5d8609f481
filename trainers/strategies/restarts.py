"""IPOP restarts (pycma's shape) for the REPS family: converge, restart bigger, keep what was found.

A restarting strategy runs until its own convergence test fires, keeps the converged policy in
:attr:`IpopRestarts.optima`, and starts again from the initial distribution with a population grown by
``incpopsize`` (Auger & Hansen's IPOP-CMA-ES). With no restarts left it has :attr:`stopped`: later
batches are drawn from the final policy and ``tell`` changes nothing. ``restarts=0`` (the default)
never restarts and leaves every update exactly as without this mixin.

The mixin owns the restart bookkeeping and its part of the saved state; the strategy it is mixed into
provides ``_tell`` (one update), ``_reset_run`` (forget the current run's samples) and ``params``.
"""

from __future__ import annotations

import abc
import logging
from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.limits import MAX_INCPOPSIZE, MAX_POPULATION, MAX_RESTARTS, grown
from dreps_gym.numerics import mean_of
from dreps_gym.validation import check_count, check_non_negative
from trainers.strategies.base import Strategy, StrategyState, check_population, largest_std

#: A restarting run has converged when its largest std is below this fraction of the initial largest
#: std. The harness ends a run as collapsed at 1e-8 (``COLLAPSE_RATIO`` of the benchmark runner), so a
#: restart must fire long before; at 1e-3 a run on a quadratic basin is already within ~1e-6 of the
#: initial reward gap, finer than the 0.1 % target, and the steps below that only polish one optimum.
RESTART_TOLSTD = 1e-3
#: ... or when the best batch reward improved by less than this fraction of the run's first batch reward
#: range over the last ``k = 10 + ⌈30 D / N⌉`` updates (pycma's tolfun/tolflatfitness history length;
#: the strategy never sees the mean's reward, only the batches').
RESTART_TOLFUN = 1e-9
#: Every run stops (or, with restarts left, restarts) once its largest standard deviation exceeds this
#: many times the initial one: pycma's ``tolupsigma`` (1e20, "creeping behaviour"). Only an unbounded
#: reward — a slope that never ends, such as ``reward = θ.sum()`` — makes the step-size path widen the
#: distribution without end; each update's variance factor is bounded by the KL bound, so the run stops
#: with every number far inside float64 (the mean has moved at most a few stds per update).
TOLUPSIGMA = 1e20
LOGGER = logging.getLogger(__name__)


class IpopRestarts(Strategy):
    """Restart bookkeeping: ``restarts`` (how many, default 0) and ``incpopsize`` (population factor).

    A run has converged when its largest std is below :data:`RESTART_TOLSTD` × the initial one or its
    best batch reward stagnated (:data:`RESTART_TOLFUN`); it then restarts from the initial distribution
    with the population ``N₀ · incpopsize^k`` (:attr:`batch_size`; N₀ is the first ask's n). As for
    pycma-IPOP, :attr:`mean` is the current run's mean (a restart moves it back to the initial mean).
    """

    #: The restart parameters and their defaults; a subclass merges them into its ``defaults``.
    restart_defaults: ClassVar[dict[str, Any]] = {"restarts": 0, "incpopsize": 2.0}
    params: dict[str, Any]

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None) -> None:
        super().__init__(mean, cov, seed)
        self._initial = self.policy
        self._initial_std = largest_std(self.policy.cov)
        self._restart = 0
        self._stopped = False
        self._stop = ""
        self._population0: int | None = None
        self._run_best = np.zeros(0)  # best batch reward of each update of the current run
        self._run_range = 0.0  # the current run's first batch reward range
        self._optima: list[tuple[Gaussian, float]] = []  # converged (policy, last batch mean reward)

    @staticmethod
    def _validate_restarts(params: dict[str, Any]) -> dict[str, Any]:
        params["restarts"] = check_count(params["restarts"], "restarts", 0, MAX_RESTARTS)
        incpopsize = params["incpopsize"]
        if (
            isinstance(incpopsize, bool)
            or not isinstance(incpopsize, (int, float))
            or not 1 <= incpopsize <= MAX_INCPOPSIZE
        ):
            raise ValueError(f"incpopsize must be a number in [1, {MAX_INCPOPSIZE:g}], got {incpopsize!r}")
        params["incpopsize"] = float(incpopsize)
        return params

    # ------------------------------------------------------------------ what the strategy sees
    @property
    def batch_size(self) -> int | None:
        """The population to ask for next: None (the caller's choice) without restarts or before the
        first ask, else ``N₀ · incpopsize^k`` after k restarts (N₀: the first ask's n)."""
        if self.params["restarts"] == 0 or self._population0 is None:
            return None
        return max(1, self._grown(self._population0))

    def _grown(self, value: int, limit: int = MAX_POPULATION) -> int:
        """``value`` × incpopsize per restart done: IPOP's growth of the population (and of the reuse),
        never past ``limit`` (:mod:`dreps_gym.limits`)."""
        return grown(value, self.params["incpopsize"], self._restart, limit)

    @property
    def optima(self) -> list[tuple[Gaussian, float]]:
        """Each converged run's final policy and its last batch's mean reward, oldest first."""
        return list(self._optima)

    def ask(self, n: int) -> np.ndarray:
        """Draw ``n`` parameter vectors from the current policy (with restarts, the first n is N₀)."""
        if self.params["restarts"] and self._population0 is None:
            self._population0 = check_population(n)
        return super().ask(n)

    # ------------------------------------------------------------------ the hooks of the strategy
    @abc.abstractmethod
    def _tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """One update of the current run."""

    @abc.abstractmethod
    def _reset_run(self) -> None:
        """Forget the current run's samples and adaptation state (called when a restart begins)."""

    # ------------------------------------------------------------------ convergence and restarts
    def _converged(self, rewards: np.ndarray) -> str:
        """The stop reason of the current run ("" while it goes on): tolupsigma, tolstd or tolfun.

        ``tolupsigma``: see :meth:`_ran_away`. ``tolstd``: largest std < :data:`RESTART_TOLSTD` × initial.
        ``tolfun``: the best batch reward improved by less than :data:`RESTART_TOLFUN` × the run's first
        batch reward range over the last ``k = 10 + ⌈30 D / N⌉`` updates.
        """
        if not self._run_best.size:
            spread = float(rewards.max() - rewards.min())
            self._run_range = spread if np.isfinite(spread) and spread > 0.0 else 1.0
        self._run_best = np.append(self._run_best, float(rewards.max()))
        if self._ran_away():
            return "tolupsigma"
        if self.policy.largest_std < RESTART_TOLSTD * self._initial_std:
            return "tolstd"
        k = 10 + int(np.ceil(30.0 * self.dim / rewards.size))
        if self._run_best.size > k:
            before, recent = self._run_best[:-k].max(), self._run_best[-k:].max()
            if recent - before < RESTART_TOLFUN * self._run_range:
                return "tolfun"
        return ""

    def _ran_away(self) -> bool:
        """True when the largest std exceeds :data:`TOLUPSIGMA` × the initial one (pycma's ``tolupsigma``):
        the step size grows without end, which only an unbounded reward makes it do. The trace bounds
        the largest eigenvalue from above, so the eigenvalues are computed only near the cap."""
        limit = TOLUPSIGMA * self._initial_std
        if float(self.policy.variances.sum()) <= limit * limit:
            return False
        return self.policy.largest_std > limit

    def _stop_run(self, reason: str) -> None:
        """End the run for good: the distribution stays final and ``tell`` changes nothing."""
        self._stopped, self._stop = True, reason
        LOGGER.warning(
            "%s stopped after %d updates (%s): the largest std is %.3g times the initial one; the policy "
            "is kept as it is (finite and positive definite)",
            self.name, self.n_updates, reason, self.policy.largest_std / self._initial_std,
        )  # fmt: skip

    def _stopped_info(self, rewards: np.ndarray) -> dict[str, Any]:
        """The info of a ``tell`` after the strategy has stopped: the batch only, nothing learnt."""
        return {
            "kl": 0.0,
            "entropy": self.policy.entropy(),
            "guard": "none",
            "reward_mean": mean_of(rewards),
            "reward_max": float(rewards.max()),
        }

    def _after_tell(self, rewards: np.ndarray) -> str:
        """Test convergence; restart (IPOP) while restarts are left, else stop."""
        reason = self._converged(rewards)
        if not reason:
            return ""
        self._stop = reason
        self._optima.append((self.policy, mean_of(rewards)))
        if self._restart >= self.params["restarts"]:
            if reason == "tolupsigma":
                self._stop_run(reason)
            self._stopped = True
            return reason
        self._restart += 1
        self._policy = self._initial
        self._reset_run()
        self._run_best, self._run_range = np.zeros(0), 0.0
        return reason

    def _tell_restarting(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """:meth:`_tell`, then the restart test; a stopped strategy only reports the batch."""
        restart, popsize = self._restart, len(rewards)
        if self._stopped:
            info = self._stopped_info(rewards)
            reason = ""
        else:
            info = self._tell(thetas, rewards)
            reason = self._after_tell(rewards)
        info.update(
            stop=reason, stopped=self._stopped, restart=self._restart, restarted=self._restart > restart,
            popsize=popsize, n_optima=len(self._optima),
        )  # fmt: skip
        return info

    # ------------------------------------------------------------------ persistence
    def _restart_state(self) -> StrategyState:
        """The restart part of the saved state (saved only when ``restarts`` > 0)."""
        data = {
            "restart": self._restart,
            "stopped": self._stopped,
            "stop": self._stop,
            "population0": self._population0,
            "run_range": self._run_range,
            "optima_rewards": [r for _, r in self._optima],
        }
        arrays = {
            "initial_mean": self._initial.mean,
            "initial_cov": self._initial.cov,
            "run_best": self._run_best,
            "optima_means": np.array([g.mean for g, _ in self._optima]).reshape(-1, self.dim),
            "optima_covs": np.array([g.cov for g, _ in self._optima]).reshape(-1, self.dim, self.dim),
        }
        return data, arrays

    def _set_restart_state(self, state: Any, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`_restart_state` saved."""
        if not isinstance(state, dict):
            raise ValueError("strategy state: 'restart' must be a mapping")
        self._initial = Gaussian(arrays["initial_mean"], arrays["initial_cov"])
        self._initial_std = largest_std(self._initial.cov)
        self._restart = check_count(state["restart"], "restart.restart", 0, self.params["restarts"])
        if not isinstance(state["stopped"], bool):
            raise ValueError(f"restart.stopped must be true or false, got {state['stopped']!r}")
        self._stopped = state["stopped"]
        self._stop = str(state.get("stop", ""))
        population0 = state.get("population0")
        self._population0 = (
            None
            if population0 is None
            else check_count(population0, "restart.population0", 1, MAX_POPULATION)
        )
        self._run_range = check_non_negative(state["run_range"], "restart.run_range")
        self._run_best = np.asarray(arrays["run_best"], dtype=np.float64).reshape(-1)
        means = np.asarray(arrays["optima_means"], dtype=np.float64).reshape(-1, self.dim)
        covs = np.asarray(arrays["optima_covs"], dtype=np.float64).reshape(-1, self.dim, self.dim)
        rewards = state["optima_rewards"]
        if not isinstance(rewards, list) or not len(rewards) == len(means) == len(covs) <= self._restart + 1:
            raise ValueError(
                f"restart.optima_rewards: {len(means)} optima are saved for {self._restart} restarts done; "
                "optima_rewards, optima_means and optima_covs must hold one entry per converged run"
            )
        self._optima = [(Gaussian(m, c), float(r)) for m, c, r in zip(means, covs, rewards, strict=True)]
