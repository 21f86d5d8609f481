"""IPOP restarts as a controller that wraps any strategy: converge, restart bigger, keep what was found.

:class:`Restarts` is pycma's ``fmin(..., restarts=k, incpopsize=f)`` (Auger & Hansen's IPOP-CMA-ES) and
evosax's ``IPOPRestart(strategy_factory, ...)`` in this package's ask/tell shape. It holds one inner
strategy per run, built by a factory given the :class:`Run` (its number k, the population
``N₀ · incpopsize^k``, the optima found so far) and the controller's random generator. Each strategy
runs its own stop test (:meth:`~trainers.strategies.base.Strategy.stop`) and halts when it fires; the
controller then keeps the converged policy in :attr:`Restarts.optima` and, with restarts left and no
final reason among the stops (``final_stops``: pycma's ``ftarget``, ...), starts the next run from the
initial distribution. With none left the last run stays halted: later batches are drawn from its final
policy and ``tell`` changes nothing.

``make_strategy(name, ..., restarts=k, incpopsize=f)`` returns a strategy wrapped this way whenever
``k > 0`` (:func:`restarting`); ``restarts=0`` returns the strategy itself, so its updates are exactly
those of a strategy that never heard of restarts. The inner strategy keeps the whole state in its own
layout (the run's number and N₀, the optima, its stop), so a model file has one layout per strategy,
the same before and after the controller existed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.limits import MAX_INCPOPSIZE, MAX_POPULATION, MAX_RESTARTS, grown
from dreps_gym.validation import check_count, check_seed
from trainers.strategies.base import Strategy, StrategyState, check_population

#: A restarting REPS-family run has converged when its largest std is below this fraction of the
#: initial largest std. The harness ends a run as collapsed at 1e-8 (``COLLAPSE_RATIO`` of the benchmark
#: runner), so a restart must fire long before; at 1e-3 a run on a quadratic basin is already within
#: ~1e-6 of the initial reward gap, finer than the 0.1 % target, and the steps below that only polish
#: one optimum.
RESTART_TOLSTD = 1e-3
#: ... or when the best batch reward improved by less than this fraction of the run's first batch reward
#: range over the last ``k = 10 + ⌈30 D / N⌉`` updates (pycma's tolfun/tolflatfitness history length;
#: the strategy never sees the mean's reward, only the batches').
RESTART_TOLFUN = 1e-9
#: Every REPS-family run stops (or, with restarts left, restarts) once its largest standard deviation
#: exceeds this many times the initial one: pycma's ``tolupsigma`` (1e20, "creeping behaviour"). Only
#: an unbounded reward — a slope that never ends, such as ``reward = θ.sum()`` — makes the step-size
#: path widen the distribution without end; each update's variance factor is bounded by the KL bound,
#: so the run stops with every number far inside float64 (the mean has moved at most a few stds per
#: update).
TOLUPSIGMA = 1e20
#: The restart parameters every restartable strategy accepts, and their defaults.
RESTART_DEFAULTS: dict[str, Any] = {"restarts": 0, "incpopsize": 2.0}


def check_restart_params(params: dict[str, Any]) -> dict[str, Any]:
    """``restarts`` an integer in [0, :data:`~dreps_gym.limits.MAX_RESTARTS`], ``incpopsize`` a number in
    [1, :data:`~dreps_gym.limits.MAX_INCPOPSIZE`] (as a float); the other entries are left as they are."""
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


@dataclass
class Run:
    """What one run of a restarting strategy knows about the restarts: shared by the controller and the
    run's strategy, which saves and restores it with the rest of its state."""

    #: The run's number k: 0 for the first run, k after k restarts.
    index: int = 0
    #: The first run's population N₀: the strategy's own (a CMA-ES's ``popsize``) or the first ask's n;
    #: None until known.
    population0: int | None = None
    #: The population factor per restart.
    incpopsize: float = 2.0
    #: Each ended run's final policy and its last batch's mean reward, oldest first (the controller's
    #: list: a run's strategy sees the optima of the runs before it, and of itself once it has ended).
    optima: list[tuple[Gaussian, float]] = field(default_factory=list)

    def grown(self, value: int, limit: int = MAX_POPULATION) -> int:
        """``value`` × incpopsize per restart done: IPOP's growth of the population (and of the REPS
        family's reuse), never past ``limit`` (:mod:`dreps_gym.limits`)."""
        return grown(value, self.incpopsize, self.index, limit)

    @property
    def popsize(self) -> int | None:
        """This run's population ``N₀ · incpopsize^k`` (at least 1); None while N₀ is unknown."""
        return None if self.population0 is None else max(1, self.grown(self.population0))


def optima_state(optima: list[tuple[Gaussian, float]], dim: int) -> StrategyState:
    """The optima as saved: their rewards (data) and their means and covariances (arrays)."""
    data = {"optima_rewards": [r for _, r in optima]}
    arrays = {
        "optima_means": np.array([g.mean for g, _ in optima]).reshape(-1, dim),
        "optima_covs": np.array([g.cov for g, _ in optima]).reshape(-1, dim, dim),
    }
    return data, arrays


def restore_optima(
    rewards: Any, arrays: dict[str, np.ndarray], dim: int, most: int, field_name: str
) -> list[tuple[Gaussian, float]]:
    """What :func:`optima_state` saved: at most ``most`` optima (one per run so far), each reward with
    its mean and covariance."""
    means = np.asarray(arrays.get("optima_means", ()), dtype=np.float64).reshape(-1, dim)
    covs = np.asarray(arrays.get("optima_covs", ()), dtype=np.float64).reshape(-1, dim, dim)
    if not isinstance(rewards, list) or not len(rewards) == len(means) == len(covs) <= most:
        raise ValueError(
            f"{field_name}: {len(means)} optima are saved for {most - 1} restarts done; optima_rewards, "
            "optima_means and optima_covs must hold one entry per converged run"
        )
    return [(Gaussian(m, c), float(r)) for m, c, r in zip(means, covs, rewards, strict=True)]


def check_population0(value: Any, field_name: str, lowest: int = 1) -> int | None:
    """A saved N₀: None (not known yet) or a population within :data:`~dreps_gym.limits.MAX_POPULATION`."""
    return None if value is None else check_count(value, field_name, lowest, MAX_POPULATION)


#: What builds one run's strategy: ``factory(run, rng)``, ``rng`` the generator every run draws from.
Factory = Callable[[Run, np.random.Generator], Strategy]


class Restarts(Strategy):
    """IPOP restarts around the strategy ``factory`` builds for each :class:`Run`.

    The controller owns the loop (ask, tell, the stop test's outcome, the next run) and reads the
    current run's strategy for everything else: its policy, its parameters, its state. Attributes the
    controller does not have are the current run's (``model.strategy.memory_repulsors()`` of a
    restarting DREPS, ``_es`` of a restarting CMA-ES). The ``tell`` info is the run's, plus ``restart``
    (the run's number), ``restarted`` (this ``tell`` began a new run), ``n_optima``; ``stopped`` is the
    controller's (true only when no run is left). The ``kl`` of a ``tell`` that restarts is the ended
    run's last update: the jump back to the initial distribution is not an update.
    """

    def __init__(self, factory: Factory, restarts: int, incpopsize: float, seed: int | None = None) -> None:
        # no super().__init__: the policy, the generator's draws and the counters are the runs'
        self._rng = np.random.default_rng(check_seed(seed))
        params = check_restart_params({"restarts": restarts, "incpopsize": incpopsize})
        self._restarts = params["restarts"]
        self._factory = factory
        self._run = Run(incpopsize=params["incpopsize"])
        self._inner = factory(self._run, self._rng)
        self._run.population0 = self._inner.batch_size
        self.name = self._inner.name

    def __getattr__(self, name: str) -> Any:
        """The current run's attribute (called only for what the controller itself lacks)."""
        if name.startswith("__") or name in ("_inner", "_run"):
            raise AttributeError(name)
        return getattr(self._inner, name)

    # ------------------------------------------------------------------ what the caller reads
    @property
    def strategy(self) -> Strategy:
        """The current run's strategy."""
        return self._inner

    @property
    def policy(self) -> Gaussian:
        return self._inner.policy

    @property
    def params(self) -> dict[str, Any]:
        """The parameters the strategy was built with (``restarts`` and ``incpopsize`` among them)."""
        params: dict[str, Any] = self._inner.params  # type: ignore[attr-defined]
        return params

    @property
    def n_updates(self) -> int:  # type: ignore[override]
        return self._inner.n_updates

    @property
    def batch_size(self) -> int | None:
        """The population to ask for next: the run's own (a CMA-ES's ``popsize``), else
        ``N₀ · incpopsize^k`` after k restarts, N₀ the first ask's n (None before it)."""
        own = self._inner.batch_size
        return own if own is not None else self._run.popsize

    @property
    def stopped(self) -> bool:
        """True once a run has stopped with no restarts left (or for a final reason): it stays halted."""
        return self._inner.stopped

    @property
    def restarts_done(self) -> int:
        return self._run.index

    @property
    def restarts_left(self) -> int:
        """How many restarts the controller may still make (0 once it has stopped)."""
        return 0 if self.stopped else self._restarts - self._run.index

    @property
    def optima(self) -> list[tuple[Gaussian, float]]:
        """Each ended run's final policy and its last batch's mean reward, oldest first."""
        return list(self._run.optima)

    def stop(self) -> dict[str, Any]:
        return self._inner.stop()

    # ------------------------------------------------------------------ ask / tell
    def ask(self, n: int | None = None) -> np.ndarray:
        """The current run's ``ask``; the first n of a strategy without a population of its own is N₀."""
        if self._run.population0 is None:
            self._run.population0 = check_population(n)
        return self._inner.ask(n)  # type: ignore[arg-type]

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """The current run's ``tell``; when it stopped the run, keep its optimum and restart if allowed."""
        running, restart = not self._inner.stopped, self._run.index
        info = self._inner.tell(thetas, rewards)
        if running and self._inner.stopped:
            self._run.optima.append((self._inner.policy, float(info["reward_mean"])))
            final = set(info["stop"]) & self._inner.final_stops
            if self._run.index < self._restarts and not final:
                self._next_run()
        info.update(
            stopped=self.stopped, restart=self._run.index, restarted=self._run.index > restart,
            n_optima=len(self._run.optima),
        )  # fmt: skip
        return info

    def _next_run(self) -> None:
        """Start run k + 1 from the initial distribution; the update count and the best reward go on."""
        ended = self._inner
        self._run.index += 1
        self._inner = self._factory(self._run, self._rng)
        self._inner.n_updates = ended.n_updates
        best = getattr(ended, "best_reward", None)
        if best is not None and hasattr(self._inner, "best_reward"):
            self._inner.best_reward = best

    # ------------------------------------------------------------------ persistence
    def get_state(self) -> StrategyState:
        """The current run's state, which holds the run (its number, N₀, the optima) in its layout."""
        return self._inner.get_state()

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Restore a saved run: the strategy restores its part and the :class:`Run` it was built with."""
        self._inner.set_state(data, arrays)


def restarting(
    cls: Callable[..., Strategy], mean: np.ndarray, cov: np.ndarray, seed: int | None, params: dict[str, Any]
) -> Strategy:
    """``cls(mean, cov, seed=seed, **params)``, wrapped in :class:`Restarts` when ``params`` asks for
    restarts: each run is ``cls(mean, cov, seed=<the shared generator>, run=<its Run>, **params)``."""
    restarts = params.get("restarts", 0)
    if not restarts or "restarts" not in getattr(cls, "defaults", {}):
        return cls(mean, cov, seed=seed, **params)  # its own check refuses a restarts it does not take
    merged = check_restart_params({**RESTART_DEFAULTS, **params})

    def factory(run: Run, rng: np.random.Generator) -> Strategy:
        return cls(mean, cov, seed=rng, run=run, **params)

    return Restarts(factory, merged["restarts"], merged["incpopsize"], seed=seed)


def check_run(params: dict[str, Any], run: Run | None) -> Run | None:
    """``run`` when the strategy restarts (``restarts`` > 0), None when it does not: a restarting strategy
    is one run of a controller, and only a controller builds one."""
    if bool(params["restarts"]) != (run is not None):
        raise ValueError(
            f"restarts={params['restarts']}: the restarts are run by a controller; build the strategy with "
            "make_strategy (trainers.strategies.restarts.restarting)"
        )
    return run
