"""CMA-ES (pycma) behind the same ask/tell interface as REPS and DREPS, maximising rewards.

It runs pycma as pycma intends:

* ``popsize=None`` is pycma's default population ``4 + ⌊3 ln D⌋``; :attr:`CMAES.batch_size` is the
  population to ask for next (the trainer asks for it instead of ``n_rollouts``);
* after every ``tell`` pycma's ``es.stop()`` is consulted. With ``restarts`` left, CMA-ES restarts as
  ``cma.fmin(..., restarts=k, incpopsize=2)`` does (IPOP-CMA-ES): from the initial mean and step size
  with the population multiplied by ``incpopsize`` per restart. With none left it has *stopped*: the
  distribution stays where pycma left it, later batches are drawn from it and ``tell`` changes nothing.
  As in ``fmin``, the stop reasons ``ftarget``, ``maxfevals`` and ``callback`` end the run even when
  restarts are left.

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
from dreps_gym.limits import MAX_INCPOPSIZE, MAX_POPULATION, MAX_RESTARTS, grown
from dreps_gym.validation import check_count, check_positive, check_samples
from trainers.strategies.base import Strategy, StrategyState, check_fixed_population, cma_info

#: Options the strategy sets itself; users change them through the strategy's own parameters.
_RESERVED_OPTIONS = {"popsize": "popsize", "randn": "seed", "seed": "seed", "CMA_stds": "the initial cov"}
#: Stop reasons after which ``cma.fmin`` does not restart either.
_FINAL_STOPS = ("ftarget", "maxfevals", "callback")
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
#: List-like pycma objects whose items are state: the recombination weights (their negative part is
#: finalised in the first ``tell``, so a fresh instance's differ in the last bits).
_ITEM_STATE = ("sp.weights",)


class _GeneratorNormal:
    """``randn(lam, N)`` for pycma, drawing from a numpy ``Generator``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def check_cma_options(options: Any) -> dict[str, Any]:
    """pycma options as a plain dict: known names only, and values that are numbers, booleans, None or
    lists of numbers.

    Strings are refused: pycma evaluates a string option as a Python expression (its filter stops
    ``__import__``, not ``9**9**8``, which never returns), and a model file or a config hands its options
    to pycma. pycma's own defaults, many of them strings, are pycma's and stay as they are.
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
        if not _is_plain(value):
            shown = repr(value) if len(repr(value)) <= 60 else f"{repr(value)[:57]}..."
            raise ValueError(
                f"cma_options.{key}: must be a number, a bool, None or a list of numbers (pycma evaluates "
                f"strings as Python code, so none are accepted), got {type(value).__name__} {shown}"
            )
    return dict(options)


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


def _is_plain(value: Any, depth: int = 0) -> bool:
    """A number, a bool or None, or a list of them nested at most twice (pycma's ``bounds`` is
    ``[lower, upper]``, each a number or a list); finite or not, never a string."""
    if isinstance(value, (list, tuple)):
        return depth < 2 and len(value) <= MAX_POPULATION and all(_is_plain(v, depth + 1) for v in value)
    return value is None or isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating))


class CMAES(Strategy):
    """pycma's ``CMAEvolutionStrategy`` with its stop criteria and optional IPOP restarts.

    The initial covariance's scale becomes σ0 (its mean standard deviation) and its shape pycma's
    ``CMA_stds``, so ``N(mean, cov)`` is the first search distribution as for the REPS family.
    Parameters: ``popsize`` (None: pycma's default ``4 + ⌊3 ln D⌋``), ``restarts`` (IPOP restarts after
    ``es.stop()``), ``incpopsize`` (population factor per restart), ``cma_options`` (other pycma options).
    """

    name = "cmaes"
    defaults: ClassVar[dict[str, Any]] = {
        "popsize": None,
        "cma_options": None,
        "restarts": 0,
        "incpopsize": 2.0,
    }

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        self.params = self._validate({**self.defaults, **params})
        stds = np.sqrt(np.diag(self._policy.cov))
        self._x0 = self._policy.mean.copy()
        self._sigma0 = check_positive(float(stds.mean()), "cov")
        self._stds = stds / self._sigma0
        self._restart = 0
        self._stopped = False
        self._stop: dict[str, Any] = {}
        self.best_reward = -math.inf
        self._pending: np.ndarray | None = None
        self._es = self._make_es(self.params["popsize"])
        self._popsize0 = int(self._es.popsize)

    def _validate(self, params: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) for strategy 'cmaes': {', '.join(unknown)}")
        if params["popsize"] is not None:
            params["popsize"] = check_count(params["popsize"], "popsize", 2, MAX_POPULATION)
        params["restarts"] = check_count(params["restarts"], "restarts", 0, MAX_RESTARTS)
        incpopsize = params["incpopsize"]
        if (
            isinstance(incpopsize, bool)
            or not isinstance(incpopsize, (int, float))
            or not 1 <= incpopsize <= MAX_INCPOPSIZE
        ):
            raise ValueError(f"incpopsize must be a number in [1, {MAX_INCPOPSIZE:g}], got {incpopsize!r}")
        params["incpopsize"] = float(incpopsize)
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
        return cma.CMAEvolutionStrategy(self._x0.tolist(), self._sigma0, options)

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
        popsize, restarts = len(thetas), self._restart
        self._pending = None
        self.best_reward = max(self.best_reward, float(rewards.max()))
        old_policy = self.policy
        if not self._stopped:
            self._es.tell(list(thetas), list(-rewards))
            self._policy = self._current_gaussian()
            self.n_updates += 1
            self._after_tell()
        return {
            **cma_info(self._policy, old_policy, self._es.sigma, rewards, self.best_reward),
            "stop": dict(self._stop) if self._restart > restarts or self._stopped else {},
            "stopped": self._stopped,
            "restart": self._restart,
            "popsize": popsize,
        }

    def _after_tell(self) -> None:
        """Consult ``es.stop()``: restart (IPOP) while restarts are left, else keep the final state."""
        stop = self._es.stop()
        if not stop:
            return
        self._stop = _jsonable(dict(stop))
        final = any(key in stop for key in _FINAL_STOPS)
        if final or self._restart >= self.params["restarts"]:
            self._stopped = True
            return
        self._restart += 1
        popsize = grown(self._popsize0, self.params["incpopsize"], self._restart, MAX_POPULATION)
        self._es = self._make_es(max(2, popsize))
        self._policy = self._current_gaussian()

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
                "restart": self._restart,
                "stopped": self._stopped,
                "stop": self._stop,
                "best_reward": self.best_reward if math.isfinite(self.best_reward) else None,
                "kinds": kinds,
                "values": values,
            },
        )
        arrays.update({f"cma.{path}": value for path, value in es_arrays.items()})
        arrays.update(x0=self._x0, stds0=self._stds)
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
        known = {"mean", "cov", "pending", "x0", "stds0"} | {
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
        self._restart = check_count(state["restart"], "cma.restart", 0, self.params["restarts"])
        self._stopped = bool(state["stopped"])
        self._stop = dict(state.get("stop") or {})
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

    def _check_restored(self, arrays: Mapping[str, np.ndarray]) -> None:
        """pycma's restored distribution must be finite and PD, and agree with the saved policy."""
        if self.dim != self._es.N or np.shape(self._es.mean) != (self.dim,):
            raise ValueError(f"CMA-ES state: cma.N is {self._es.N}, the policy has dimension {self.dim}")
        for attr in ("mean", "sigma", "pc"):
            if not np.all(np.isfinite(np.asarray(getattr(self._es, attr), dtype=float))):
                raise ValueError(f"CMA-ES state: cma.{attr} holds NaN or inf")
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
        _check_same_type(path, current, value)
        if isinstance(current, np.ndarray) and isinstance(value, np.ndarray) and current.shape != value.shape:
            raise ValueError(f"CMA-ES state: cma.{path} has shape {value.shape}, pycma's has {current.shape}")
        setattr(owner, attr, value)
        restored[path] = value


def _check_same_type(path: str, current: Any, value: Any) -> None:
    """A restored value must be of the kind pycma's fresh instance holds there: a string where pycma
    counts iterations (``countiter``) would only fail inside a later ``tell``. ``None`` in the fresh
    instance (set later by pycma) takes any plain value; numbers take numbers."""
    if current is None or isinstance(current, np.ndarray):
        return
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


def _restore_items(es: Any, path: str, value: Any) -> None:
    if path not in _ITEM_STATE:
        raise ValueError(f"CMA-ES state: cma.{path} is not part of pycma's search state")
    items = _resolve(es, path)
    if not isinstance(value, list) or len(value) != len(items):
        raise ValueError(f"CMA-ES state: cma.{path} must be a list of {len(items)} numbers")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise ValueError(f"CMA-ES state: cma.{path} must hold finite numbers")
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
        raise ValueError(f"{field} has an unknown kind {kind!r} or a wrong value {value!r}")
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
