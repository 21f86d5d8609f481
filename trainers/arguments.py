"""The trainer's argument checks and how a ``strategy=`` argument becomes a strategy object.

Kept apart from the training loop (:mod:`trainers.trainer`) so that the loop reads as SB3's does, and so
that every argument error is raised in one place with a message naming the argument.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np

from trainers.strategies import STRATEGIES, make_strategy
from trainers.strategies.restarts import restarting


def integral(value: Any) -> Any:
    """``1e5`` -> ``100000`` (SB3 accepts float budgets); other values are left for the check to judge."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def canonical_name(name: str) -> str:
    """Registry key for ``name`` (``nreps`` and ``ndreps`` are the same strategy)."""
    key = name.lower()
    return "ndreps" if key == "nreps" else key


def check_init_mean(init_mean: Any, dim: int) -> np.ndarray:
    """The initial policy mean: zeros for None, a scalar broadcast to ``dim``, else a finite vector."""
    if init_mean is None:
        return np.zeros(dim)
    mean = np.asarray(init_mean, dtype=np.float64)
    if mean.ndim == 0:
        mean = np.full(dim, float(mean))
    if mean.shape != (dim,) or not np.all(np.isfinite(mean)):
        raise ValueError(f"init_mean must be a finite vector of length {dim}, got shape {mean.shape}")
    return mean


def check_init_std(init_std: Any, dim: int) -> np.ndarray:
    """The initial standard deviations: a positive scalar broadcast to ``dim``, or one per parameter."""
    try:
        std = np.asarray(init_std, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"init_std must be a positive number or vector, got {init_std!r}") from None
    if std.ndim == 0:
        std = np.full(dim, float(std))
    if std.shape != (dim,) or not np.all(np.isfinite(std)) or np.any(std <= 0):
        raise ValueError(f"init_std must be positive and finite (a scalar or length {dim}), got {init_std!r}")
    return std


def reject_sb3_policy_form(cls_name: str, env: Any) -> None:
    """SB3 takes ``Algo("MlpPolicy", env)``; here there is no policy network, the env comes first."""
    if isinstance(env, str) and env.endswith("Policy"):
        raise TypeError(
            f"{cls_name}({env!r}, env) is SB3's form with a policy network; here the policy is the Gaussian "
            f"search distribution and the env comes first: {cls_name}(env, ...)"
        )


def reject_strategy_kwarg(cls_name: str, kwargs: Mapping[str, Any]) -> None:
    """The thin classes (``DREPS(env)``, ...) fix their strategy."""
    if "strategy" in kwargs:
        raise ValueError(f"{cls_name} fixes the strategy; use EpisodicTrainer(env, strategy=...) instead")


def has_strategy_interface(obj: Any) -> bool:
    """What the trainer needs of a strategy object: ``ask``, ``tell``, ``mean`` and ``cov``."""
    return all(hasattr(obj, attr) for attr in ("ask", "tell", "mean", "cov"))


def is_registered(name: Any) -> bool:
    """True if ``name`` is a built-in strategy's registry name (any case, ``nreps`` included)."""
    return isinstance(name, str) and canonical_name(name) in STRATEGIES


def accepted_params(cls: type) -> set[str] | None:
    """Keyword parameters ``cls(mean, cov, seed, ...)`` accepts, or None if unknown (``**kwargs``).

    The built-in strategies take ``**params`` but list their keys in a ``defaults`` dict.
    """
    defaults = getattr(cls, "defaults", None)
    if isinstance(defaults, Mapping):
        return set(defaults)
    params = inspect.signature(cls).parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return {p.name for p in params} - {"mean", "cov", "seed"}


#: The trainer's own keywords (``EpisodicTrainer.__init__``; a test keeps the two equal). Everything else
#: goes to the strategy, so a misspelt trainer keyword lands there and must be suggested from both lists.
TRAINER_KEYWORDS = (
    "env", "strategy", "n_rollouts", "init_mean", "init_std", "tensorboard_log", "seed", "verbose",
    "n_envs", "env_kwargs", "log_policy_mean", "image_interval", "rollout_backend", "rollout_workers",
    "rollout_timeout",
)  # fmt: skip


def check_strategy_params(cls: type, name: str, params: Mapping[str, Any]) -> None:
    """Refuse keyword arguments neither the trainer nor the strategy takes: the closest name of either
    (``n_rollout`` → the trainer's ``n_rollouts``), then both lists."""
    accepted = accepted_params(cls)
    unknown = sorted(set(params) - accepted) if accepted is not None else []
    if unknown:
        known = {**dict.fromkeys(TRAINER_KEYWORDS, "a trainer argument"), **dict.fromkeys(accepted, name)}
        guesses = [difflib.get_close_matches(u, list(known), n=1, cutoff=0.6) for u in unknown]
        hints = [
            f"{u!r}: did you mean {g[0]!r} ({known[g[0]]})?"
            for u, g in zip(unknown, guesses, strict=True)
            if g
        ]
        raise ValueError(
            f"unknown parameter(s) {unknown} for strategy {name!r} or the trainer"
            + (f"; {' '.join(hints)}" if hints else ".")
            + f" The trainer takes {list(TRAINER_KEYWORDS)}; strategy {name!r} takes {sorted(accepted)}."
        )


def build_strategy(
    strategy: Any, mean: np.ndarray, cov: np.ndarray, seed: int | None, params: dict[str, Any]
) -> Any:
    """A strategy from a registry name, a class (built as ``cls(mean, cov, seed=seed, **params)``) or an
    instance (used as it is: it must match the dimension and take no ``params``)."""
    if isinstance(strategy, str):
        key = canonical_name(strategy)
        if key not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; available: {sorted(STRATEGIES)}")
        check_strategy_params(STRATEGIES[key], key, params)
        return make_strategy(key, mean, cov, seed=seed, **params)
    if isinstance(strategy, type):
        if not all(hasattr(strategy, attr) for attr in ("ask", "tell")):
            raise TypeError(f"strategy class {strategy.__name__} has no ask/tell: not a strategy")
        check_strategy_params(strategy, strategy.__name__, params)
        return restarting(strategy, mean, cov, seed, params)
    if not has_strategy_interface(strategy):
        raise TypeError(
            "strategy must be a registry name, a strategy class or an object with ask, tell, mean and "
            f"cov; got {type(strategy).__name__} {strategy!r}"
        )
    if params:
        raise ValueError(f"strategy parameters {sorted(params)} cannot be applied to a strategy instance")
    if np.size(strategy.mean) != mean.size:
        raise ValueError(f"strategy has dimension {np.size(strategy.mean)} but the env needs {mean.size}")
    return strategy
