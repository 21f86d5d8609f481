"""YAML experiment configs: loading and validation with messages that name the offending key.

Schema (every key but ``name``, ``env``, ``n_rollouts``, ``updates`` and ``strategies`` is optional)::

    name: multimodal2d                  # run / folder name: letters, digits, ``-`` and ``_``
    description: free text
    env: {id: dreps_gym/Multimodal2D-v0, kwargs: {}}
    n_rollouts: 100                     # rollouts per update (N)
    updates: 40                         # total_timesteps = n_rollouts * updates
    init_std: 1.0                       # initial policy N(init_mean or 0, init_std^2 I)
    init_mean: [0.0, 0.0]               # a number or one per parameter
    n_envs: 1                           # >1: rollouts shared by that many sub-processes (SubprocVecEnv)
    seeds: 50                           # how many seeds a comparison runs (0 .. seeds-1)
    threshold: -11.53                   # success threshold on the reward of the policy mean
    evaluation:                         # step envs behind the episodic wrapper only (envs.evaluation)
      n_episodes: 10                    # episodes per score of the policy mean
      every: 200                        # training rollouts between scores (default: about 20 per run)
      final_episodes: 100               # episodes of the last policy's score (0: no final score)
    strategies:                         # name -> parameters; names come from the strategy registry
      dreps: {epsilon: 0.5, n_reuse: 400}

Strategy names are checked against :data:`trainers.strategies.STRATEGIES` plus whatever other modules
add to :data:`EXTRA_STRATEGIES` (baseline runners register ``cmaes``, SB3 agents, ... there), so new
entries need no change here. Parameters of registry strategies are checked by building the strategy once.
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dreps_gym.limits import MAX_ENVS, MAX_POPULATION, MAX_SEEDS, MAX_UPDATES
from dreps_gym.validation import short_repr

#: Other strategy-like entries allowed under ``strategies`` (e.g. baselines): name -> parameter check,
#: a callable raising ``ValueError``/``TypeError`` on bad parameters, or None to accept any mapping.
EXTRA_STRATEGIES: dict[str, Callable[[Mapping[str, Any]], None] | None] = {}
#: Modules imported (when they exist) before validating, so they can fill :data:`EXTRA_STRATEGIES`.
PLUGIN_MODULES: tuple[str, ...] = ("trainers.experiments.baselines",)

_REQUIRED = ("name", "env", "n_rollouts", "updates", "strategies")
_OPTIONAL = ("description", "init_std", "init_mean", "n_envs", "seeds", "threshold", "plugins", "evaluation")
_EVALUATION_KEYS = ("n_episodes", "every", "final_episodes")
_ENV_KEYS = ("id", "kwargs")
#: A single safe path component: no separators, and never ``.``/``..`` or a hidden name.
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}$")


class ConfigError(ValueError):
    """An invalid config; the message names the key (e.g. ``strategies.dreps.epsilon``)."""


def load_config(path: str | Path, allow_plugins: bool = False) -> dict[str, Any]:
    """Read a YAML config and return it validated, with defaults filled in (``allow_plugins``: see
    :func:`validate_config`)."""
    path = Path(path)
    raw = read_yaml(path)
    try:
        return validate_config(raw, allow_plugins)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


#: A config file's size; the values it may expand to (a YAML alias repeats a value without copying it,
#: so a 3 KB file can stand for 10⁹ values that the checks would then walk) and how deep they nest.
MAX_CONFIG_BYTES = 1 << 20
MAX_CONFIG_VALUES = 100_000
MAX_CONFIG_DEPTH = 32


def read_yaml(path: str | Path) -> Any:
    """A YAML file's data (``yaml.safe_load``: no Python objects), its size bounded before it is read and
    its expanded size and depth bounded before anything walks it; every flaw is one :class:`ConfigError`."""
    from dreps_gym.extras import require

    yaml = require("yaml", "reading a YAML config")

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    size = path.stat().st_size
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: {size:,} bytes; a config holds at most {MAX_CONFIG_BYTES:,}")
    try:
        raw = yaml.load(path.read_text(encoding="utf-8"), Loader=_loader())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(err).split())[:300]}") from err
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply (at most {MAX_CONFIG_DEPTH} levels)") from None
    problem = _oversized(raw)
    if problem:
        raise ConfigError(f"{path}: {problem}")
    return raw


def _loader() -> type:
    """``yaml.SafeLoader`` whose integers have at most 100 digits (``int()`` of 5,000 digits raises a
    ``ValueError`` with no position; this names the line)."""
    import yaml

    class BoundedLoader(yaml.SafeLoader):
        def construct_yaml_int(self, node: Any) -> int:
            if len(str(node.value)) > 100:
                raise yaml.constructor.ConstructorError(
                    None, None, f"an integer of {len(str(node.value)):,} characters", node.start_mark
                )
            return super().construct_yaml_int(node)

    BoundedLoader.add_constructor("tag:yaml.org,2002:int", BoundedLoader.construct_yaml_int)
    return BoundedLoader


def _oversized(value: Any) -> str | None:
    """What makes ``value`` too big, counting every repetition an alias makes, or None.

    The walk stops at the bound, so its cost is bounded whatever the aliases expand to.
    """
    budget = MAX_CONFIG_VALUES
    stack: list[tuple[Any, tuple[Any, ...]]] = [(value, ())]
    while stack:
        node, path = stack.pop()
        where = _dotted(path)
        if len(path) > MAX_CONFIG_DEPTH:
            return f"{where}: nested deeper than {MAX_CONFIG_DEPTH} levels"
        if isinstance(node, (Mapping, list)):
            budget -= len(node)
            if budget < 0:
                keys = _dotted(path[: next((i for i, k in enumerate(path) if isinstance(k, int)), len(path))])
                return (
                    f"{keys or '(top level)'}: the config expands to more than {MAX_CONFIG_VALUES:,} values "
                    "(YAML aliases repeat a value; write the values out)"
                )
            items = node.items() if isinstance(node, Mapping) else enumerate(node)
            stack.extend((item, (*path, key)) for key, item in items)
    return None


def _dotted(path: tuple[Any, ...]) -> str:
    return "".join(f"[{k}]" if isinstance(k, int) else f"{'.' if i else ''}{k}" for i, k in enumerate(path))


def validate_config(raw: Any, allow_plugins: bool = False) -> dict[str, Any]:
    """Check ``raw`` against the schema above; return a normalised copy or raise :class:`ConfigError`.

    A config may come from anyone, and importing a module runs its code: the modules it names (its
    ``plugins``, the ``module`` of an ``env.id`` written ``module:id``) are imported only with
    ``allow_plugins`` (the command line's ``--allow-plugins``); without it such a config is refused.
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(f"(top level): a config must be a mapping of keys, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (allowed: {', '.join(_REQUIRED + _OPTIONAL)})")
    for key in _REQUIRED:
        if key not in raw:
            raise ConfigError(f"{key}: missing required key")
    plugins = _plugins(raw.get("plugins", []))
    if plugins:
        _check_allowed(f"plugins: would import {', '.join(map(repr, plugins))}", allow_plugins)
    load_plugin_modules(plugins)
    name = _name(raw["name"], "name")
    env, dim = _env(raw["env"], allow_plugins)
    cfg: dict[str, Any] = {
        "name": name,
        "plugins": plugins,
        "description": _text(raw.get("description", ""), "description"),
        "env": env,
        "n_rollouts": _integer(raw["n_rollouts"], "n_rollouts", 1, MAX_POPULATION),
        "updates": _integer(raw["updates"], "updates", 1, MAX_UPDATES),
        "init_std": _positive_or_list(raw.get("init_std", 1.0), "init_std"),
        "init_mean": _mean(raw.get("init_mean"), "init_mean"),
        "n_envs": _integer(raw.get("n_envs", 1), "n_envs", 1, MAX_ENVS),
        "seeds": _integer(raw.get("seeds", 1), "seeds", 1, MAX_SEEDS),
        "threshold": _optional_number(raw.get("threshold"), "threshold"),
    }
    _check_dimension(cfg, dim)
    cfg["evaluation"] = _evaluation(raw.get("evaluation"), cfg["n_rollouts"], cfg["updates"])
    cfg["strategies"] = _strategies(raw["strategies"])
    cfg["total_timesteps"] = cfg["n_rollouts"] * cfg["updates"]
    return cfg


def _check_allowed(what: str, allow_plugins: bool) -> None:
    if not allow_plugins:
        raise ConfigError(
            f"{what}; a config imports modules only when allowed: pass --allow-plugins (allow_plugins=True "
            "in Python) if you trust it"
        )


def _check_dimension(cfg: Mapping[str, Any], dim: int | None) -> None:
    """A list ``init_mean``/``init_std`` has one entry per policy parameter: the env's action size D."""
    for key in ("init_mean", "init_std"):
        value = cfg[key]
        if dim is not None and isinstance(value, list) and len(value) != dim:
            raise ConfigError(
                f"{key}: {len(value)} values, but {cfg['env']['id']} has {dim} policy parameters (give "
                f"{dim} values, or one number for all)"
            )


# ------------------------------------------------------------------ field checks
def evaluation_plan(config: Mapping[str, Any]) -> dict[str, int]:
    """The config's ``evaluation`` section, or its defaults for a config built without validation."""
    plan = config.get("evaluation")
    return dict(plan) if plan else _evaluation(None, config["n_rollouts"], config["updates"])


def _evaluation(value: Any, n_rollouts: int, updates: int) -> dict[str, int]:
    """How the policy mean is scored on a step env: the defaults give about 20 scores a run."""
    from envs.evaluation import N_EVAL_EPISODES, N_FINAL_EPISODES

    value = {} if value is None else value
    if not isinstance(value, Mapping):
        raise ConfigError(f"evaluation: must be a mapping of {', '.join(_EVALUATION_KEYS)}, got {value!r}")
    unknown = sorted(set(value) - set(_EVALUATION_KEYS))
    if unknown:
        raise ConfigError(f"evaluation.{unknown[0]}: unknown key (allowed: {', '.join(_EVALUATION_KEYS)})")
    every = n_rollouts * max(1, math.ceil(updates / 20))
    return {
        "n_episodes": _integer(value.get("n_episodes", N_EVAL_EPISODES), "evaluation.n_episodes", 1, 10_000),
        "every": _integer(value.get("every", every), "evaluation.every", 1, n_rollouts * updates),
        "final_episodes": _integer(
            value.get("final_episodes", N_FINAL_EPISODES), "evaluation.final_episodes", 0, 10_000
        ),
    }


def _name(value: Any, key: str) -> str:
    if not isinstance(value, str) or not _NAME.match(value):
        raise ConfigError(
            f"{key}: must be one path component of letters, digits, '-', '_' or '.' (not starting with "
            f"'.' or '-'), got {value!r}"
        )
    return value


def _text(value: Any, key: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{key}: must be a string, got {value!r}")
    return value


def _integer(value: Any, key: str, minimum: int, maximum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not minimum <= value <= maximum:
        raise ConfigError(f"{key}: must be an integer in [{minimum}, {maximum:,}], got {short_repr(value)}")
    return value


def _number(value: Any, key: str) -> float:
    number = float(value) if isinstance(value, float) else math.inf
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() <= 1000:
        number = float(value)
    if not math.isfinite(number):
        raise ConfigError(f"{key}: must be a finite number, got {short_repr(value)}")
    return number


def _optional_number(value: Any, key: str) -> float | None:
    return None if value is None else _number(value, key)


def _positive_or_list(value: Any, key: str) -> float | list[float]:
    if isinstance(value, list):
        values = [_number(v, f"{key}[{i}]") for i, v in enumerate(value)]
        if not values or any(v <= 0 for v in values):
            raise ConfigError(f"{key}: must be a non-empty list of positive numbers, got {value!r}")
        return values
    number = _number(value, key)
    if number <= 0:
        raise ConfigError(f"{key}: must be positive, got {value!r}")
    return number


def _mean(value: Any, key: str) -> float | list[float] | None:
    if value is None:
        return None
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"{key}: must not be an empty list")
        return [_number(v, f"{key}[{i}]") for i, v in enumerate(value)]
    return _number(value, key)


def _env(value: Any, allow_plugins: bool) -> tuple[dict[str, Any], int | None]:
    """The normalised ``env`` entry and the env's number of policy parameters (None when the env could
    not be made here)."""
    if isinstance(value, str):
        value = {"id": value}
    if not isinstance(value, Mapping):
        raise ConfigError(f"env: must be a mapping with 'id' and optional 'kwargs', got {value!r}")
    unknown = sorted(set(value) - set(_ENV_KEYS))
    if unknown:
        raise ConfigError(f"env.{unknown[0]}: unknown key (allowed: env.id, env.kwargs)")
    env_id = value.get("id")
    if not isinstance(env_id, str) or not env_id:
        raise ConfigError(f"env.id: must be a Gymnasium id string, got {env_id!r}")
    module = env_id.rpartition(":")[0]
    if module and module != "dreps_gym" and module not in sys.modules:
        _check_allowed(f"env.id: {env_id!r} would import the module {module!r}", allow_plugins)
    _check_registered(env_id)
    kwargs = value.get("kwargs") or {}
    if not isinstance(kwargs, Mapping) or not all(isinstance(k, str) for k in kwargs):
        raise ConfigError(f"env.kwargs: must be a mapping of keyword arguments, got {kwargs!r}")
    return {"id": env_id, "kwargs": dict(kwargs)}, _check_env_kwargs(env_id, kwargs)


def _check_env_kwargs(env_id: str, kwargs: Mapping[str, Any]) -> int | None:
    """Check ``env.kwargs`` against the env class's signature now, not as a worker's traceback later;
    return the env's number of policy parameters when it could be made.

    Entry points that are not a class (a factory, ``**kwargs``) accept whatever they are given.
    """
    import gymnasium as gym

    try:
        entry = gym.spec(env_id.split(":")[-1] if ":" in env_id else env_id).entry_point
    except gym.error.Error:
        return None  # a ``module:id`` whose module registers it on import: checked when it is made
    if entry == "envs.wrappers:make_episodic" and "max_episode_steps" in kwargs:
        raise ConfigError(
            "env.kwargs.max_episode_steps: gym.make would take it as the time limit of the one-step "
            "episodic env, which its episodes never see; give the underlying env's time limit as "
            "env.kwargs.env_kwargs: {max_episode_steps: N}"
        )
    target = _resolve_entry_point(entry)
    if target is None:
        return None
    make_params = set(inspect.signature(gym.make).parameters) - {"id", "kwargs"}
    check_signature(target, {k: v for k, v in kwargs.items() if k not in make_params}, "env.kwargs")
    return _make_env_once(env_id, kwargs)


def _make_env_once(env_id: str, kwargs: Mapping[str, Any]) -> int | None:
    """Make the env (and close it) so that its own checks judge the values: ``dim: 1000000000`` is an
    int like the default, and only the env knows its bound. Construction is cheap (no simulator
    starts before the first rollout); an env whose extra is missing is left for the run to report.
    Returns the size of its action (one policy parameter each), or None for a non-``Box`` space."""
    import gymnasium as gym

    try:
        env = gym.make(env_id, **kwargs)
    except (gym.error.DependencyNotInstalled, ImportError):
        return None
    except (TypeError, ValueError) as err:
        raise ConfigError(f"env.kwargs: {' '.join(str(err).split())[:300]}") from None
    try:
        space = env.action_space
        return int(np.prod(space.shape)) if isinstance(space, gym.spaces.Box) else None
    finally:
        env.close()


def _resolve_entry_point(entry: Any) -> Callable[..., Any] | None:
    if callable(entry):
        return entry
    if not isinstance(entry, str) or ":" not in entry:
        return None
    module, _, attr = entry.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"env.id: its entry point {entry!r} cannot be imported ({err})") from None


def check_signature(target: Callable[..., Any], params: Mapping[str, Any], key: str) -> None:
    """Raise :class:`ConfigError` ``KEY.NAME: ...`` for a name ``target`` does not take, or a value whose
    type differs from the parameter's default (``dim: three`` where the default is ``2``).

    Defaults, not annotations, give the expected type: they are always evaluated objects, and a
    default of ``None`` (or none at all) accepts anything.
    """
    parameters = inspect.signature(target).parameters
    prefix = f"{key}." if key else ""
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    for name, value in params.items():
        if name not in parameters:
            if takes_any:
                continue
            allowed = ", ".join(p for p in parameters if p not in ("self", "args", "kwargs"))
            raise ConfigError(f"{prefix}{name}: unknown keyword (allowed: {allowed})")
        expected = _expected_types(parameters[name].default)
        if expected is not None and not _is_instance(value, expected):
            names = " or ".join(t.__name__ for t in expected)
            raise ConfigError(f"{prefix}{name}: must be {names} like its default, got {value!r}")


def _expected_types(default: Any) -> tuple[type, ...] | None:
    if default is None or default is inspect.Parameter.empty:
        return None
    if isinstance(default, bool):
        return (bool,)
    if isinstance(default, int):
        return (int,)
    if isinstance(default, float):
        return (float, int)
    if isinstance(default, str):
        return (str,)
    if isinstance(default, (list, tuple)):
        return (list, tuple)
    if isinstance(default, Mapping):
        return (Mapping,)
    return None  # objects, schedules, classes: too varied to check by type


def _is_instance(value: Any, expected: tuple[type, ...]) -> bool:
    if isinstance(value, bool) and bool not in expected:
        return False
    return isinstance(value, expected)


def _plugins(value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"plugins: must be a list of importable module names, got {value!r}")
    return list(value)


def load_plugin_modules(modules: Iterable[str]) -> None:
    """Import a config's ``plugins``: modules that register strategies (``STRATEGIES[name] = cls``) or
    baselines (:data:`EXTRA_STRATEGIES`). Workers call this too, so a plugin's names exist there."""
    for index, module in enumerate(modules):
        try:
            importlib.import_module(module)
        except ImportError as err:
            raise ConfigError(f"plugins[{index}]: cannot import {module!r} ({err})") from None


def _load_plugins() -> list[str]:
    """Import :data:`PLUGIN_MODULES` (they fill :data:`EXTRA_STRATEGIES`); return why any could not be.

    Only done when a config names a strategy the registry lacks, so plain configs never import torch.
    """
    problems = []
    for module in PLUGIN_MODULES:
        try:
            importlib.import_module(module)
        except ImportError as err:  # e.g. stable-baselines3 not installed: those names stay unknown
            if not (isinstance(err, ModuleNotFoundError) and err.name == module):
                problems.append(f"{module} could not be imported ({err})")
    return problems


def _check_registered(env_id: str) -> None:
    """Reject ids Gymnasium does not know (``module:id`` ids are imported only when made, so pass)."""
    from dreps_gym.registration import check_env_id

    try:
        check_env_id(env_id, "env.id")
    except ValueError as err:
        raise ConfigError(str(err)) from None


def known_strategies() -> list[str]:
    """Every name allowed under ``strategies``: the registry plus :data:`EXTRA_STRATEGIES` (plugins on)."""
    from trainers.strategies import STRATEGIES

    _load_plugins()
    return sorted(set(STRATEGIES) | set(EXTRA_STRATEGIES))


def _strategies(value: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(value, Mapping) or not value:
        raise ConfigError(f"strategies: must be a non-empty mapping of name -> parameters, got {value!r}")
    from trainers.strategies import STRATEGIES

    out: dict[str, dict[str, Any]] = {}
    for name, params in value.items():
        key = f"strategies.{name}"
        if name not in STRATEGIES and name not in EXTRA_STRATEGIES:
            problems = _load_plugins()
            if name not in EXTRA_STRATEGIES:
                hint = f" ({'; '.join(problems)})" if problems else ""
                raise ConfigError(f"{key}: unknown strategy; known: {', '.join(known_strategies())}{hint}")
        params = {} if params is None else params
        if not isinstance(params, Mapping) or not all(isinstance(k, str) for k in params):
            raise ConfigError(f"{key}: must be a mapping of parameters, got {params!r}")
        _check_strategy_params(name, dict(params), key)
        out[name] = dict(params)
    return out


def _check_strategy_params(name: str, params: dict[str, Any], key: str) -> None:
    """Build the strategy once (2-D, cheap) so bad values fail now, naming the parameter's key."""
    from trainers.strategies import STRATEGIES

    if name in EXTRA_STRATEGIES:
        check = EXTRA_STRATEGIES[name]
        if check is not None:
            try:
                check(params)
            except ConfigError as err:  # names the parameter relative to the strategy
                raise ConfigError(f"{key}.{err}") from None
            except (TypeError, ValueError) as err:
                raise ConfigError(f"{key}: {err}") from None
        return
    cls = STRATEGIES[name]
    defaults = getattr(cls, "defaults", None)
    if isinstance(defaults, Mapping):
        unknown = sorted(set(params) - set(defaults))
        if unknown:
            raise ConfigError(
                f"{key}.{unknown[0]}: unknown parameter (allowed: {', '.join(sorted(defaults))})"
            )
    _check_cma_options(params.get("cma_options"), key)  # first: it names the option and suggests one
    from trainers.strategies.restarts import restarting

    try:
        restarting(cls, np.zeros(2), np.eye(2), 0, params)
    except (TypeError, ValueError) as err:
        bad = next((p for p in params if p in str(err)), None)
        where = f"{key}.{bad}" if bad else key
        raise ConfigError(f"{where}: invalid value: {err}") from None


def _check_cma_options(options: Any, key: str) -> None:
    """Name the first option pycma does not know, with a suggestion (before the strategy is built)."""
    if not isinstance(options, Mapping) or not options:
        return
    from trainers.strategies.cmaes import unknown_cma_options

    for option, near in unknown_cma_options(options).items():
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise ConfigError(f"{key}.cma_options.{option}: not a pycma option{hint}")
