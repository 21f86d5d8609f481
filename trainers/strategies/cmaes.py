"""CMA-ES (pycma) behind the same ask/tell interface as REPS and DREPS, maximising rewards.

It runs pycma as pycma intends:

* ``popsize=None`` is pycma's default population ``4 + ⌊3 ln D⌋``; :attr:`CMAES.batch_size` is the
  population to ask for next (the trainer asks for it instead of ``n_rollouts``);
* after every ``tell`` pycma's ``es.stop()`` is consulted; once it fires the strategy has *stopped*
  (:meth:`CMAES.stop` is pycma's stop dict): the distribution stays where pycma left it, later batches
  are drawn from it and ``tell`` changes nothing. With ``restarts``, ``make_strategy`` wraps it in the
  restart controller (:class:`~trainers.strategies.restarts.Restarts`), which restarts it as
  ``cma.fmin(..., restarts=k, incpopsize=2)`` does (IPOP-CMA-ES): from the initial mean and step size
  with the population multiplied by ``incpopsize`` per restart. As in ``fmin``, the stop reasons
  ``ftarget``, ``maxfevals`` and ``callback`` end the run even when restarts are left.

pycma draws its samples with ``np.random`` unless told otherwise; here its ``randn`` option is pointed at
the strategy's own generator, so a seed fixes the run. ``get_state`` stores pycma's object as plain data
(the numbers, strings and arrays of its attributes, walked recursively) and ``set_state`` builds a fresh
``CMAEvolutionStrategy`` with the same options and writes those values back: nothing is pickled, and a
model file can only hand numbers and arrays to pycma's existing objects.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.extras import require
from dreps_gym.limits import MAX_COUNT, MAX_INCPOPSIZE, MAX_POPULATION
from dreps_gym.validation import check_count, check_positive, check_samples, short_repr
from trainers.strategies.base import Strategy, StrategyState, check_fixed_population, check_stop, cma_info
from trainers.strategies.restarts import (
    RESTART_DEFAULTS,
    Run,
    check_restart_params,
    check_run,
    optima_state,
    restore_optima,
)

#: Options the strategy sets itself; users change them through the strategy's own parameters.
_RESERVED_OPTIONS = {"popsize": "popsize", "randn": "seed", "seed": "seed", "CMA_stds": "the initial cov"}
#: Stop reasons after which ``cma.fmin`` does not restart either.
_FINAL_STOPS = frozenset({"ftarget", "maxfevals", "callback"})
#: pycma attributes that are not part of the search state: settings rebuilt from the options, logging,
#: caches of evaluated solutions, wall-clock timers.
_NOT_STATE = frozenset(
    {
        "opts", "inopts", "inputargs", "logger", "gp", "boundary_handler", "archive", "sent_solutions",
        "_injected_solutions_archive", "_round_integer_variables", "timer", "sp", "sp0", "_es_opts",
        "more_to_write", "all_best", "all_stoppings", "_tell2_args", "callbackstop", "const",
    }
)  # fmt: skip
_SCALARS = (bool, int, float, str, type(None))
#: pycma's settings, derived from the options, the dimension and the population: a fresh instance built
#: with the same options and population computes them, and a saved value must equal its (``damps = 0``
#: divided by zero, ``sm.dimension = 1e308`` sliced by a float, ``cs = -1`` made the covariance NaN).
_SETTINGS = frozenset(
    {
        "N_pheno", "sm.dimension", "sigma_vec.dim", "sigma0", "mean_shift_samples",
        "adapt_sigma.cs", "adapt_sigma.damps", "adapt_sigma.max_delta_log_sigma", "adapt_sigma.dampdown_fac",
        "adapt_sigma._popsize", "sm._lam", "sm._mueff", "sm.condition_limit", "sm.constant_trace",
        "sm.lazy_update_gap", "_stoptolxstagnation.delta", "_stoptolxstagnation.time_delta_expo",
        "_stoptolxstagnation.time_delta_frac", "_stoptolxstagnation.time_delta_offset",
    }
)  # fmt: skip
#: pycma's hooks for learning rates that change during a run: None unless pycma's module is patched
#: (``cma.evolution_strategy._c1_dynamic``), so a saved value must be what the fresh instance holds; a rate
#: of 1 made pycma's variances negative, one of 0 failed its assertion.
_HOOKS = frozenset({"c1_dynamic", "cc_dynamic", "cmu_dynamic"})
#: The one list of strings in pycma's state: the stop reasons met so far.
_STRING_LISTS = frozenset({"_stopdict.stoplist"})
#: Evolution paths: of the order of √D standard deviations; past 10¹⁰⁰ their outer products (the rank-one
#: update) leave float64.
_PATHS = frozenset({"pc", "adapt_sigma.ps"})
_MAX_PATH = 1e100
#: Injected solutions waiting for the next ``ask``: a saved state has none (pycma expects arrays there).
_EMPTY = frozenset({"pop_injection_directions", "pop_injection_solutions"})
#: List-like pycma objects whose items are state: the recombination weights (their negative part is
#: finalised in the first ``tell``, so a fresh instance's differ in the last bits).
_ITEM_STATE = ("sp.weights",)


class _GeneratorNormal:
    """``randn(lam, N)`` for pycma, drawing from a numpy ``Generator``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


#: The pycma options a strategy, a config or a model file may set, each with its documented range
#: (``docs/guarantees.md``): ``(kind, lowest, highest)``, kind ``"bool"``, ``"count"`` (an integer),
#: ``"number"`` (an int or float, never NaN; ±inf only where the range reaches it) or ``"bool-or-count"``.
#: Any other option (logging and file output, callbacks, samplers, bounds) is refused: each one pycma reads
#: is a way for a file to hang it (``CMA_mu: 10**8`` took pycma past 25 s) or to make it write files.
#: ``CMA_mu`` is also checked against the population (at most ``popsize`` parents).
CMA_OPTIONS: dict[str, tuple[str, float, float]] = {
    "CMA_active": ("bool", 0, 1),
    "CMA_elitist": ("bool", 0, 1),
    "CMA_diagonal": ("bool-or-count", 0, MAX_COUNT),
    "CMA_mu": ("count", 1, MAX_POPULATION),
    "CMA_cmean": ("number", 1e-6, 10.0),
    "CMA_on": ("number", 0.0, 10.0),
    "CMA_rankmu": ("number", 0.0, 10.0),
    "CMA_rankone": ("number", 0.0, 10.0),
    "CSA_dampfac": ("number", 1e-6, 1e6),
    "popsize_factor": ("number", 1.0, MAX_INCPOPSIZE),
    "ftarget": ("number", -math.inf, math.inf),
    "maxfevals": ("number", 1.0, math.inf),
    "maxiter": ("number", 1.0, math.inf),
    "tolfun": ("number", 0.0, 1e300),
    "tolfunhist": ("number", 0.0, 1e300),
    "tolfunrel": ("number", 0.0, 1e300),
    "tolx": ("number", 0.0, 1e300),
    "tolupsigma": ("number", 1.0, math.inf),
    "tolfacupx": ("number", 1.0, math.inf),
    "tolconditioncov": ("number", 1.0, math.inf),
    "tolflatfitness": ("count", 0, MAX_COUNT),
    "tolstagnation": ("count", 0, MAX_COUNT),
    "minstd": ("number", 0.0, 1e300),
    "mindx": ("number", 0.0, 1e300),
}


def check_cma_options(options: Any) -> dict[str, Any]:
    """pycma options as a plain dict: only those of :data:`CMA_OPTIONS`, each within its range.

    Strings are refused: pycma evaluates a string option as a Python expression (its filter stops
    ``__import__``, not ``9**9**8``, which never returns), and a model file or a config hands its options
    to pycma. Numbers are bounded for the same reason: pycma allocates and loops by them before any
    check of its own. pycma's own defaults, many of them strings, are pycma's and stay as they are.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"cma_options must be a mapping of pycma options, got {type(options).__name__}")
    unknown = sorted(unknown_cma_options(options))
    if unknown:
        raise ValueError(f"cma_options: unknown pycma option(s) {unknown} (see cma.CMAOptions())")
    for key, value in options.items():
        if key in _RESERVED_OPTIONS:
            raise ValueError(f"cma_options: {key!r} is set by the strategy; use its {_RESERVED_OPTIONS[key]}")
        if key not in CMA_OPTIONS:
            raise ValueError(
                f"cma_options.{key}: not an option a model may carry (those are {', '.join(CMA_OPTIONS)})"
            )
        _check_cma_option(key, value)
    return {key: _plain(value) for key, value in options.items()}


def _check_cma_option(key: str, value: Any) -> None:
    """One option's value of the kind and within the range :data:`CMA_OPTIONS` gives it."""
    kind, lowest, highest = CMA_OPTIONS[key]
    is_bool = isinstance(value, (bool, np.bool_))
    is_int = isinstance(value, (int, np.integer)) and not is_bool
    is_number = is_int or (isinstance(value, (float, np.floating)) and not math.isnan(value))
    if isinstance(value, str):
        raise ValueError(
            f"cma_options.{key}: must be a number or a bool (pycma evaluates strings as Python code, so "
            f"none are accepted), got str {short_repr(value)}"
        )
    ok = {
        "bool": is_bool,
        "count": is_int and lowest <= value <= highest,
        "bool-or-count": is_bool or (is_int and lowest <= value <= highest),
        "number": is_number and lowest <= value <= highest,
    }[kind]
    if not ok:
        span = f"in [{lowest:g}, {highest:g}]"
        wanted = {"bool": "true or false", "bool-or-count": f"a bool or an integer {span}"}
        what = wanted.get(kind, f"{'an integer' if kind == 'count' else 'a number'} {span}")
        raise ValueError(f"cma_options.{key}: must be {what}, got {type(value).__name__} {short_repr(value)}")


def _plain(value: Any) -> Any:
    """numpy scalars as Python ones (the options go into JSON)."""
    return value.item() if isinstance(value, np.generic) else value


def _cma() -> Any:
    """pycma, imported when a CMA-ES strategy is first built (the ``baselines`` extra)."""
    return require("cma", "the cmaes strategy (pycma's CMA-ES)")


def unknown_cma_options(options: Mapping[str, Any]) -> dict[str, list[str]]:
    """The names in ``options`` that pycma does not know, each with up to three known names it may mean
    (same first four letters). pycma itself checks them only when the first population is asked for."""
    known = sorted(_cma().CMAOptions())
    return {
        str(name): [k for k in known if k.lower().startswith(str(name).lower()[:4])][:3]
        for name in options
        if name not in known
    }


class CMAES(Strategy):
    """pycma's ``CMAEvolutionStrategy`` with its stop criteria and optional IPOP restarts.

    The initial covariance's scale becomes σ0 (its mean standard deviation) and its shape pycma's
    ``CMA_stds``, so ``N(mean, cov)`` is the first search distribution as for the REPS family.
    Parameters: ``popsize`` (None: pycma's default ``4 + ⌊3 ln D⌋``), ``restarts`` (IPOP restarts after
    ``es.stop()``), ``incpopsize`` (population factor per restart), ``cma_options`` (other pycma options).
    """

    name = "cmaes"
    defaults: ClassVar[dict[str, Any]] = {"popsize": None, "cma_options": None, **RESTART_DEFAULTS}
    final_stops = _FINAL_STOPS

    def __init__(
        self,
        mean: np.ndarray,
        cov: np.ndarray,
        seed: int | np.random.Generator | None = None,
        *,
        run: Run | None = None,
        **params: Any,
    ) -> None:
        """``run``: the restart controller's run this strategy is (``restarts`` > 0 needs one); run k > 0
        starts with the population ``N₀ · incpopsize^k``."""
        super().__init__(mean, cov, seed)
        self.params = self._validate({**self.defaults, **params})
        self._run = check_run(self.params, run)
        stds = np.sqrt(np.diag(self._policy.cov))
        self._x0 = self._policy.mean.copy()
        self._sigma0 = check_positive(float(stds.mean()), "cov")
        self._stds = stds / self._sigma0
        self._stopped = False
        self._stop: dict[str, Any] = {}
        self.best_reward = -math.inf
        self._pending: np.ndarray | None = None
        self._es = self._make_es(self._run_popsize(run))
        self._popsize0 = int(self._es.popsize) if run is None or run.population0 is None else run.population0
        if run is not None and run.index > 0:  # a restart's policy is pycma's fresh one (C0 up to rounding)
            self._policy = self._current_gaussian()

    def _run_popsize(self, run: Run | None) -> int | None:
        """The population: ``popsize`` (None: pycma's default) in a first run, ``N₀ · incpopsize^k`` (at
        least 2, pycma's smallest) in run k > 0."""
        if run is None or run.index == 0 or run.popsize is None:
            return self.params["popsize"]
        return max(2, run.popsize)

    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy 'cmaes': {', '.join(unknown)}")
        if params["popsize"] is not None:
            params["popsize"] = check_count(params["popsize"], "popsize", 2, MAX_POPULATION)
        params = check_restart_params(params)
        params["cma_options"] = check_cma_options(params["cma_options"]) or None
        return params

    def _make_es(self, popsize: int | None) -> Any:
        cma = _cma()

        options = {
            "CMA_stds": self._stds.tolist(),
            "randn": _GeneratorNormal(self._rng),
            "seed": np.nan,
            "verbose": -9,
            **(self.params["cma_options"] or {}),
        }
        if popsize is not None:
            options["popsize"] = int(popsize)
        self._check_population(options)
        return cma.CMAEvolutionStrategy(self._x0.tolist(), self._sigma0, options)

    def _check_population(self, options: Mapping[str, Any]) -> None:
        """pycma's population (``popsize``, else its default ``4 + ⌊3 ln D⌋``, times ``popsize_factor``)
        within :data:`MAX_POPULATION`, and ``CMA_mu`` parents at most that many, before pycma sees them."""
        base = options.get("popsize") or 4 + int(3 * math.log(self.dim))
        population = int(base * float(options.get("popsize_factor", 1)))
        if population > MAX_POPULATION:
            raise ValueError(
                f"cma_options.popsize_factor: a population of {population:,}; at most {MAX_POPULATION:,}"
            )
        mu = options.get("CMA_mu")
        if mu is not None and mu > population:
            raise ValueError(f"cma_options.CMA_mu: {mu:,} parents exceed the population of {population}")

    # ------------------------------------------------------------------ what the trainer reads
    @property
    def batch_size(self) -> int:
        """The population to ask for next (pycma's ``popsize``; it grows after an IPOP restart)."""
        return int(self._es.popsize)

    # ------------------------------------------------------------------ ask / tell
    def ask(self, n: int | None = None) -> np.ndarray:
        """``batch_size`` samples; ``n`` may be given but must equal it (pycma's population is fixed)."""
        check_fixed_population(n, self.batch_size, "CMA-ES")
        if self._stopped:
            self._pending = self._policy.sample(self.batch_size, self._rng)
        else:
            self._pending = np.asarray(self._es.ask(), dtype=np.float64)
        return self._pending.copy()

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        if self._pending is None:
            raise ValueError("CMA-ES needs ask() before each tell()")
        if len(thetas) != len(self._pending):
            raise ValueError(f"thetas has {len(thetas)} rows but ask() gave {len(self._pending)}")
        self._pending = None
        self.best_reward = max(self.best_reward, float(rewards.max()))
        old_policy, stop = self.policy, {}
        if not self._stopped:
            self._es.tell(list(thetas), list(-rewards))
            self._policy = self._current_gaussian()
            self.n_updates += 1
            stop = _jsonable(dict(self._es.stop()))
            if stop:  # pycma's stop test fired: halt (a restart controller may start the next run)
                self._stopped, self._stop = True, stop
        return cma_info(
            self._policy, old_policy, self._es.sigma, rewards, self.best_reward, dict(stop), self._stopped
        )

    def _current_gaussian(self) -> Gaussian:
        """pycma's distribution N(m, σ² C) (C including the CMA_stds scaling), made symmetric PD.

        With ``CMA_diagonal: true`` (sep-CMA-ES) pycma keeps no matrix at all: C is the identity and the
        variances live in its diagonal decoding, so the policy is a diagonal Gaussian (O(D) per update).
        """
        mean = np.asarray(self._es.mean, dtype=np.float64)
        scaling = np.asarray(self._es.sigma_vec.scaling, dtype=np.float64) * np.ones(self.dim)
        if self._es.sm.covariance_matrix is None:
            return Gaussian.diagonal(mean, self._es.sigma**2 * scaling**2)
        cov = self._es.sigma**2 * np.asarray(self._es.sm.covariance_matrix, dtype=np.float64)
        cov = scaling[:, None] * cov * scaling[None, :]
        return Gaussian(mean, 0.5 * (cov + cov.T))

    def condition_number(self) -> float:
        """Condition number of the current search covariance (largest / smallest eigenvalue)."""
        eig = np.linalg.eigvalsh(self._policy.cov)
        return float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf

    # ------------------------------------------------------------------ persistence
    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        kinds, values, es_arrays = _snapshot(self._es)
        data.update(
            params=self.params,
            cma={
                "popsize": self.batch_size,
                "popsize0": self._popsize0,
                "sigma0": self._sigma0,
                "restart": 0 if self._run is None else self._run.index,
                "stopped": self._stopped,
                "stop": self._stop,
                "best_reward": self.best_reward if math.isfinite(self.best_reward) else None,
                "kinds": kinds,
                "values": values,
            },
        )
        arrays.update({f"cma.{path}": value for path, value in es_arrays.items()})
        arrays.update(x0=self._x0, stds0=self._stds)
        if self._run is not None:
            optima_data, optima_arrays = optima_state(self._run.optima, self.dim)
            data["cma"].update(optima_data)
            arrays.update(optima_arrays)
        if self._pending is not None:
            arrays["pending"] = self._pending
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        state = data.get("cma")
        if not isinstance(state, dict):
            raise ValueError(
                "CMA-ES state: data lacks 'cma' (files from before format 2 held a pickle, "
                "which is never loaded; re-train or re-save with this version)"
            )
        known = {"mean", "cov", "pending", "x0", "stds0", "optima_means", "optima_covs"} | {
            f"cma.{p}" for p, k in state.get("kinds", {}).items() if _is_array_kind(k)
        }
        unexpected = sorted(set(arrays) - known)
        if unexpected:
            raise ValueError(
                f"CMA-ES state: unexpected array(s) {unexpected}; its state is plain arrays only"
            )
        super().set_state(data, arrays)
        self.params = self._validate({**self.defaults, **data.get("params", {})})
        self._x0 = np.array(arrays["x0"], dtype=np.float64).reshape(self.dim)
        self._stds = np.array(arrays["stds0"], dtype=np.float64).reshape(self.dim)
        self._sigma0 = check_positive(float(state["sigma0"]), "cma.sigma0")
        self._popsize0 = check_count(state["popsize0"], "cma.popsize0", 2, MAX_POPULATION)
        restart = check_count(state["restart"], "cma.restart", 0, self.params["restarts"])
        self._stopped = bool(state["stopped"])
        self._stop = check_stop(state.get("stop"), "cma.stop")
        if self._run is not None:
            self._restore_run(self._run, restart, state, arrays)
        best = state.get("best_reward")
        self.best_reward = -math.inf if best is None else float(best)
        self._es = self._make_es(check_count(state["popsize"], "cma.popsize", 2, MAX_POPULATION))
        es_arrays = {key[4:]: value for key, value in arrays.items() if key.startswith("cma.")}
        _restore(self._es, state["kinds"], state["values"], es_arrays)
        if not hasattr(self._es, "timer"):  # pycma makes its wall-clock timer in the first ask
            from cma.utilities.utils import ElapsedWCTime

            self._es.timer = ElapsedWCTime()
        self._pending = np.asarray(arrays["pending"], dtype=np.float64) if "pending" in arrays else None
        self._check_restored(arrays)

    def _restore_run(
        self, run: Run, restart: int, state: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> None:
        """The run this state was saved in: its number, N₀ and the optima (none in files from before the
        restart controller, which kept no optima of a CMA-ES)."""
        run.index, run.population0 = restart, self._popsize0
        rewards = state.get("optima_rewards", [])
        run.optima[:] = restore_optima(rewards, arrays, self.dim, restart + 1, "cma.optima_rewards")

    def _check_restored(self, arrays: Mapping[str, np.ndarray]) -> None:
        """pycma's restored distribution must be finite and PD, and agree with the saved policy."""
        if self.dim != self._es.N or np.shape(self._es.mean) != (self.dim,):
            raise ValueError(f"CMA-ES state: cma.N is {self._es.N}, the policy has dimension {self.dim}")
        for attr in ("mean", "sigma", "pc"):
            if not np.all(np.isfinite(np.asarray(getattr(self._es, attr), dtype=float))):
                raise ValueError(f"CMA-ES state: cma.{attr} holds NaN or inf")
        scaling = self._es.sigma_vec.scaling
        for attr, values in (("sm.D", getattr(self._es.sm, "D", None)), ("sigma_vec.scaling", scaling)):
            if values is not None and not np.all(np.asarray(values, dtype=float) > 0.0):
                raise ValueError(f"CMA-ES state: cma.{attr} must be positive (pycma samples with it)")
        try:
            restored = self._current_gaussian()
        except ValueError as err:
            raise ValueError(f"CMA-ES state: cma.sm.C: {err}") from err
        if not np.allclose(restored.mean, arrays["mean"], rtol=1e-12, atol=1e-12) or not np.allclose(
            restored.cov, arrays["cov"], rtol=1e-9, atol=1e-300
        ):
            raise ValueError("CMA-ES state: pycma's mean/covariance disagree with the saved mean/cov")
        self._policy = restored


# ---------------------------------------------------------------------------------------------- plain data
def _jsonable(value: Any) -> Any:
    """pycma's stop dict (and similar) with numpy scalars/arrays turned into JSON values."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value if isinstance(value, _SCALARS) else repr(value)


def _is_array_kind(kind: Any) -> bool:
    return kind in ("array", "arrays")


def _walk(obj: Any, prefix: str = "", seen: set[int] | None = None) -> Iterator[tuple[str, Any]]:
    """``(path, value)`` of every data attribute of pycma's object tree (see :data:`_NOT_STATE`).

    Each pycma object is visited once (some hold references back to the strategy object).
    """
    seen = {id(obj)} if seen is None else seen
    for key, value in sorted(vars(obj).items()):
        if key in _NOT_STATE or key.startswith("__"):
            continue
        path = f"{prefix}{key}"
        if _is_pycma_object(value):
            if id(value) not in seen:
                seen.add(id(value))
                yield from _walk(value, path + ".", seen)
        else:
            yield path, value


def _is_pycma_object(value: Any) -> bool:
    return type(value).__module__.startswith("cma.") and hasattr(value, "__dict__")


def _classify(value: Any) -> str | None:
    """The stored kind of a value, or None for what is not data (functions, generators, ...)."""
    if isinstance(value, np.ndarray):
        return "array" if value.dtype.kind in "biuf" else None
    if isinstance(value, np.generic):
        return {"f": "float64", "i": "int64", "b": "bool_"}.get(value.dtype.kind)
    if isinstance(value, _SCALARS):
        return "scalar"
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, (*_SCALARS, np.generic)) for v in value):
            return "list" if isinstance(value, list) else "tuple"
        shapes = {np.shape(v) for v in value if isinstance(v, np.ndarray)}
        if len(shapes) == 1 and all(isinstance(v, np.ndarray) and v.dtype.kind in "biuf" for v in value):
            return "arrays"
    return None


def _snapshot(es: Any) -> tuple[dict[str, str], dict[str, Any], dict[str, np.ndarray]]:
    """pycma's state as ``(kinds, JSON values, arrays)``; shared arrays are stored once ("alias")."""
    kinds: dict[str, str] = {}
    values: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    seen: dict[int, str] = {}
    for path, value in _walk(es):
        kind = _classify(value)
        if kind is None:
            continue
        if kind == "array" and id(value) in seen:
            kinds[path], values[path] = "alias", seen[id(value)]
            continue
        kinds[path] = kind
        if kind == "array":
            seen[id(value)] = path
            arrays[path] = np.array(value)
        elif kind == "arrays":
            arrays[path] = np.stack(value)
        else:
            values[path] = _jsonable(value)
    for path in _ITEM_STATE:
        kinds[path], values[path] = "items", [float(x) for x in _resolve(es, path)]
    return kinds, values, arrays


def _resolve(es: Any, path: str) -> Any:
    for name in path.split("."):
        es = getattr(es, name)
    return es


def _restore(es: Any, kinds: Any, values: Any, arrays: Mapping[str, np.ndarray]) -> None:
    """Write a snapshot back into a fresh ``CMAEvolutionStrategy`` built with the same options.

    Only data reaches pycma: each path must lead through pycma's own objects of the fresh instance, and a
    value may only replace data (never a method, function or sub-object).
    """
    if not isinstance(kinds, dict) or not isinstance(values, dict):
        raise ValueError("CMA-ES state: cma.kinds and cma.values must be mappings")
    restored: dict[str, Any] = {}
    for path, kind in sorted(kinds.items(), key=lambda item: item[1] == "alias"):
        if kind == "items":
            _restore_items(es, path, values.get(path))
            continue
        if kind == "alias":
            value = restored.get(values.get(path))
            if value is None:
                raise ValueError(f"CMA-ES state: cma.{path} aliases an unknown array")
        else:
            value = _decode(path, kind, values, arrays)
        owner, attr = _owner(es, path)
        current = getattr(owner, attr, None)
        if current is not None and _classify(current) is None:
            raise ValueError(f"CMA-ES state: cma.{path} would replace pycma's {type(current).__name__}")
        value = _check_same_type(path, current, value)
        _check_range(path, kind, current, value)
        if isinstance(current, np.ndarray) and isinstance(value, np.ndarray) and current.shape != value.shape:
            raise ValueError(f"CMA-ES state: cma.{path} has shape {value.shape}, pycma's has {current.shape}")
        setattr(owner, attr, value)
        restored[path] = value


def _check_same_type(path: str, current: Any, value: Any) -> Any:
    """A restored value of the kind pycma's fresh instance holds there, as pycma would hold it.

    A string where pycma counts iterations (``countiter``) or computes a rate (``c1_dynamic``, None until
    the first update) would only fail inside a later ``tell``: a string is taken only where the fresh
    instance holds one, and ``None`` in the fresh instance takes None, a bool or a number. Numbers
    take numbers (a float where pycma holds a float, so ``cs = 2**63`` is not a Python int reaching
    ``np.sqrt``); every integer is within ±2⁵³ and no number is NaN (see :func:`_check_plain`)."""
    if not isinstance(value, np.ndarray) and not _holds_arrays(value):
        _check_plain(path, value, strings=isinstance(current, str) or path in _STRING_LISTS)
    if current is None or isinstance(current, np.ndarray):
        return value
    numbers = (int, float, np.integer, np.floating)
    if isinstance(current, (bool, np.bool_)):
        same = isinstance(value, (bool, np.bool_))
    elif isinstance(current, numbers):
        same = isinstance(value, numbers) and not isinstance(value, (bool, np.bool_))
    elif isinstance(current, (list, tuple)):
        same = isinstance(value, (list, tuple))
    else:
        same = isinstance(value, type(current))
    if not same:
        kind, given = type(current).__name__, type(value).__name__
        raise ValueError(f"CMA-ES state: cma.{path} must be {kind} like pycma's, got {given}")
    if isinstance(current, (float, np.floating)) and not isinstance(value, (float, np.floating)):
        return float(value)
    return value


def _check_range(path: str, kind: str, current: Any, value: Any) -> None:
    """pycma's settings and hooks equal the fresh instance's, its paths are bounded, its counters (a
    non-negative int in the fresh instance) are non-negative (ints when saved as plain JSON numbers,
    as pycma keeps them; a saved numpy float is pycma's own later float), and no injection is pending."""
    field = f"CMA-ES state: cma.{path}"
    same = bool(np.array_equal(value, current)) or (_is_nan(value) and _is_nan(current))
    if path in _SETTINGS and current is not None and not same:
        raise ValueError(
            f"{field}: {short_repr(value)}, but pycma computes {short_repr(current)} from the options"
        )
    if path in _HOOKS and not (value is None and current is None):
        raise ValueError(f"{field}: pycma's hook holds {short_repr(current)}, got {short_repr(value)}")
    if path in _PATHS and isinstance(value, np.ndarray) and not np.all(np.abs(value) <= _MAX_PATH):
        raise ValueError(f"{field}: an evolution path within ±1e100, got {float(np.abs(value).max()):g}")
    if path in _EMPTY and value:
        raise ValueError(f"{field}: pending injected solutions are not restored; must be empty")
    counter = isinstance(current, int) and not isinstance(current, bool) and current >= 0
    if not counter or not isinstance(value, (int, float, np.floating)) or isinstance(value, bool):
        return
    if (kind == "scalar" and not isinstance(value, int)) or not 0 <= value < math.inf:
        raise ValueError(f"{field}: a count, an integer >= 0, got {short_repr(value)}")


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _holds_arrays(value: Any) -> bool:
    return isinstance(value, list) and any(isinstance(v, np.ndarray) for v in value)


def _check_plain(path: str, value: Any, strings: bool) -> None:
    """None, a bool, an integer within ±2⁵³, a float that is not NaN (±inf: pycma's own start values),
    a string only where ``strings``; lists of those, one level deep."""
    items = value if isinstance(value, (list, tuple)) else [value]
    for item in items:
        if item is not value and (isinstance(item, (list, tuple)) or item is None):
            raise ValueError(f"CMA-ES state: cma.{path} must be a flat list of numbers, bools or strings")
        if isinstance(item, str) and not strings:
            raise ValueError(f"CMA-ES state: cma.{path}: a string where pycma holds none, {short_repr(item)}")
        is_int = isinstance(item, (int, np.integer)) and not isinstance(item, (bool, np.bool_))
        if is_int and abs(int(item)) > MAX_COUNT:
            raise ValueError(f"CMA-ES state: cma.{path}: integers lie within ±2**53, got {short_repr(item)}")
        if isinstance(item, (float, np.floating)) and math.isnan(item):
            raise ValueError(f"CMA-ES state: cma.{path} is NaN")


def _restore_items(es: Any, path: str, value: Any) -> None:
    if path not in _ITEM_STATE:
        raise ValueError(f"CMA-ES state: cma.{path} is not part of pycma's search state")
    items = _resolve(es, path)
    if not isinstance(value, list) or len(value) != len(items):
        raise ValueError(f"CMA-ES state: cma.{path} must be a list of {len(items)} numbers")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise ValueError(f"CMA-ES state: cma.{path} must hold finite numbers")
    if not np.allclose(value, list(items), rtol=1e-9, atol=1e-12):  # they follow from the population
        raise ValueError(
            f"CMA-ES state: cma.{path}: pycma's recombination weights follow from the population and "
            "CMA_mu; these differ from what it computes (a first tell changes only their last bits)"
        )
    items[:] = [float(v) for v in value]


def _decode(path: str, kind: str, values: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> Any:
    field = f"CMA-ES state: cma.{path}"
    if kind in ("array", "arrays"):
        if path not in arrays:
            raise ValueError(f"{field} is missing from the arrays")
        array = np.array(arrays[path])
        if array.dtype.kind not in "biuf":
            raise ValueError(f"{field} must be numeric, got dtype {array.dtype}")
        return array if kind == "array" else list(array)
    if path not in values:
        raise ValueError(f"{field} is missing from the data")
    value = values[path]
    if kind == "scalar":
        if not isinstance(value, _SCALARS):
            raise ValueError(f"{field} must be a number, string, bool or null, got {type(value).__name__}")
        return value
    if kind in ("list", "tuple"):
        if not isinstance(value, list) or not all(isinstance(v, _SCALARS) for v in value):
            raise ValueError(f"{field} must be a list of numbers")
        return value if kind == "list" else tuple(value)
    casts = {"float64": np.float64, "int64": np.int64, "bool_": np.bool_}
    if kind not in casts or isinstance(value, (str, list, dict, type(None))):
        raise ValueError(f"{field} has an unknown kind {kind!r} or a wrong value {short_repr(value)}")
    _check_plain(path, value, strings=False)
    return casts[kind](value)


def _owner(es: Any, path: str) -> tuple[Any, str]:
    """The pycma object that holds ``path``'s last attribute, reached through pycma objects only."""
    *parents, attr = path.split(".")
    obj = es
    for name in parents:
        if name in _NOT_STATE or name.startswith("_" * 2):
            raise ValueError(f"CMA-ES state: cma.{path} is not part of pycma's search state")
        obj = getattr(obj, name, None)
        if not _is_pycma_object(obj):
            raise ValueError(f"CMA-ES state: cma.{path} does not lead through pycma's objects")
    if not attr.isidentifier() or attr.startswith("__") or attr in _NOT_STATE:
        raise ValueError(f"CMA-ES state: cma.{path} is not a data attribute")
    return obj, attr
