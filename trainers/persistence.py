"""Saving, loading and SB3's parameter API of the trainer: the glue between a model and its file.

The file format itself (a zip of JSON and ``.npz`` data, never a pickle, every flaw one ``ValueError``
naming the file and the field) is :mod:`trainers.save_util`; this module decides what of a trainer goes
into a file and how a file becomes a trainer again. :class:`TrainerPersistence` is mixed into
:class:`trainers.trainer.EpisodicTrainer`.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Mapping
from typing import Any

import numpy as np
from stable_baselines3.common import utils as sb3_utils

import dreps_gym
from trainers.arguments import TRAINER_KEYWORDS, canonical_name, is_registered
from trainers.rollouts import GymLike
from trainers.save_util import (
    FORMAT_NAME,
    FORMAT_VERSION,
    PathOrFile,
    check_strategy_arrays,
    describe,
    field_errors,
    read_model_archive,
    read_model_file,
    write_model_file,
)
from trainers.state import SETTINGS, TrainerState
from trainers.strategies.base import restore_generator
from trainers.strategies.restarts import Restarts

#: Key of the JSON part of the strategy's state in :meth:`TrainerPersistence.get_parameters`.
STATE_KEY = "state"
#: Settings a model file never chooses, whatever it holds: where outputs are written. Files of earlier
#: versions stored ``tensorboard_log``; it is ignored, and ``load(..., tensorboard_log=...)`` sets it.
CALLER_CHOOSES = frozenset({"tensorboard_log"})
#: The trainer settings a model file holds under ``hyperparameters`` (what :meth:`save` writes: the
#: settings of :class:`trainers.state.TrainerState`); any other key is refused, so a file cannot hand the
#: trainer a keyword it never saved (``init_mean``, a path).
SAVED_HYPERPARAMETERS = frozenset(SETTINGS)
#: Prefix of the env's observation-normaliser arrays in a model file.
NORMALIZER_PREFIX = "env.normalizer."


class TrainerPersistence:
    """``save``/``load``, ``get_parameters``/``set_parameters`` (SB3's names and signatures).

    A file holds the trainer's :class:`~trainers.state.TrainerState` (:func:`state_record` writes it,
    :meth:`load` rebuilds it: the settings through the constructor, the progress by :func:`restore_progress`),
    the strategy's state (its ``get_state``/``set_state``) and the env's observation normaliser when the
    env has one.
    """

    # what the trainer provides (see trainers.trainer.EpisodicTrainer)
    _fixed_strategy: str | None
    state: TrainerState
    strategy: Any
    _batch_env: Any
    policy: Any

    # ------------------------------------------------------------------ model files
    def save(self, path: PathOrFile) -> None:
        """Write the model file (see :mod:`trainers.save_util`) to a path or a binary file object.

        Like SB3, ``.zip`` is appended to a path without it. The env is not saved (pass it to :meth:`load`).
        """
        data, arrays = self._get_save_data()
        write_model_file(path, data, arrays, f"dreps_gym {dreps_gym.__version__}")

    def _get_save_data(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        strategy_data, strategy_arrays = self._strategy_state()
        state_data, arrays = state_record(self.state)
        strategy = {
            "name": getattr(self.strategy, "name", None),
            "class": _class_path(self.strategy),
            **state_data.pop("strategy"),  # the parameters it was built with
            "state": strategy_data,
        }
        data = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "dreps_gym_version": dreps_gym.__version__,
            "trainer_class": type(self).__name__,
            "strategy": strategy,
            **state_data,
        }
        arrays.update({f"strategy.{key}": np.asarray(value) for key, value in strategy_arrays.items()})
        normalizer = self._env_with("get_normalizer_state")
        if normalizer is not None:  # e.g. the linear policy's running observation statistics (ARS V2)
            state = normalizer.get_normalizer_state()
            arrays.update({f"{NORMALIZER_PREFIX}{key}": np.asarray(value) for key, value in state.items()})
        return data, arrays

    def _env_with(self, method: str) -> Any:
        """The in-process env (unwrapped) when it has ``method``, else None (SubprocVecEnv workers keep
        their own state, which a model file cannot hold)."""
        env = self._batch_env.unwrapped if self._batch_env is not None else None
        return env if env is not None and callable(getattr(env, method, None)) else None

    def _strategy_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        if not (hasattr(self.strategy, "get_state") and hasattr(self.strategy, "set_state")):
            raise TypeError(
                f"{type(self.strategy).__name__} has no get_state/set_state, so it cannot be saved"
            )
        return self.strategy.get_state()

    @classmethod
    def load(
        cls,
        path: PathOrFile,
        env: GymLike | None = None,
        device: Any = "auto",
        custom_objects: Mapping[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> Any:
        """Rebuild a model saved by :meth:`save`; ``learn(..., reset_num_timesteps=False)`` continues it.

        SB3's signature: ``device`` is accepted and ignored (everything runs on the CPU in numpy);
        ``custom_objects`` and ``kwargs`` override saved settings (e.g. ``verbose``). A file never chooses
        a path: ``tensorboard_log`` is the caller's (``load(path, env, tensorboard_log="runs/")``, default
        None: no TensorBoard), whatever the file holds, and a saved ``env_id`` naming a module
        (``module:id``) is accepted only when that module is already imported;
        ``print_system_info`` prints the saved and the current system info as SB3 does; ``force_reset`` is
        accepted (the env is always reset before training: an episode is one step, none is half done).
        ``strategy=`` may name the saved strategy (or pass its class or an instance of it, e.g. for a
        class that cannot be imported); another strategy is refused. Any flaw in the file raises one
        ``ValueError`` naming the file and the field.
        """
        del device, force_reset  # accepted for SB3 compatibility (see the docstring)
        data, arrays, saved_info = read_model_archive(path)
        name = describe(path)
        if print_system_info:
            print("== CURRENT SYSTEM INFO ==")
            sb3_utils.get_system_info()
            print("== SAVED MODEL SYSTEM INFO ==")
            print(saved_info or "(this model file has no system info)")
        saved = _saved_settings(name, data["hyperparameters"])
        settings = {**saved, **dict(custom_objects or {}), **kwargs}
        if "n_envs" not in settings or ("n_envs" not in kwargs and not isinstance(env, str)):
            settings["n_envs"] = 1  # sub-processes are only made from an id; a given env is used as it is
        strat = data["strategy"]
        strategy, params = cls._strategy_to_load(name, strat, settings.pop("strategy", None))
        if cls._fixed_strategy is None:
            settings["strategy"] = strategy
        elif canonical_name(str(strat.get("name"))) != canonical_name(cls._fixed_strategy):
            raise ValueError(f"{name} holds a {strat.get('name')!r} model; load it with EpisodicTrainer.load")
        with field_errors(name, "hyperparameters"):
            model = cls(env, init_mean=arrays["init_mean"], init_std=arrays["init_std"], **settings, **params)
        model._restore(name, data, arrays)
        return model

    def _restore(self, name: str, data: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        """Put a file's strategy state, counters and generator state into this freshly built model."""
        strategy_arrays = {k[len("strategy.") :]: v for k, v in arrays.items() if k.startswith("strategy.")}
        _, reference = self._strategy_state()
        check_strategy_arrays(name, strategy_arrays, reference, self.state.init_mean.size)
        with field_errors(name, "strategy.state"):
            self.strategy.set_state(data["strategy"]["state"], strategy_arrays)
        restore_progress(name, self.state, data)
        self._restore_normalizer(name, arrays)

    def _restore_normalizer(self, name: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Put a saved observation normaliser back into the env, after ``set_env``'s seeded reset (which
        empties it); a file without one leaves the env's as it is."""
        state = {k[len(NORMALIZER_PREFIX) :]: v for k, v in arrays.items() if k.startswith(NORMALIZER_PREFIX)}
        env = self._env_with("set_normalizer_state")
        if state and env is not None:
            with field_errors(name, "env.normalizer"):
                env.set_normalizer_state(state)

    @classmethod
    def _strategy_to_load(
        cls, name: str, strat: Mapping[str, Any], requested: Any
    ) -> tuple[Any, dict[str, Any]]:
        """The strategy to build for a saved one, and its parameters; another strategy is an error."""
        saved = strat.get("name")
        params = dict(strat["params"])
        trainer_keys = sorted(set(params) & set(TRAINER_KEYWORDS))
        if trainer_keys:  # e.g. tensorboard_log: a file would choose where outputs go
            raise ValueError(
                f"{name}: strategy.params.{trainer_keys[0]}: a trainer setting, never a strategy parameter "
                "(a model file does not choose it; pass it to load)"
            )
        if requested is None:
            return cls._saved_strategy(name, strat), params
        saved_class = str(strat["class"]).partition(":")[2]
        if isinstance(requested, str):
            same = isinstance(saved, str) and canonical_name(requested) == canonical_name(saved)
        else:
            kind = requested if isinstance(requested, type) else type(requested)
            same = kind.__qualname__ == saved_class
        if not same:
            raise ValueError(
                f"{name} holds a {saved!r} model ({saved_class}); strategy={requested!r} cannot load it "
                "(omit strategy= to rebuild the saved one)"
            )
        return requested, (params if isinstance(requested, str | type) else {})

    @staticmethod
    def _saved_strategy(name: str, strat: Mapping[str, Any]) -> Any:
        """The registry name of the saved strategy, else its class, looked up as ``module:qualname``.

        The module must already be imported: a model file never makes Python import (run) a module, so a
        class of your own is found once the code that defines it is loaded, or pass it as ``strategy=``.
        """
        saved = strat.get("name")
        if is_registered(saved):
            return saved
        module_name, _, qualname = str(strat["class"]).partition(":")
        obj: Any = sys.modules.get(module_name)
        for part in qualname.split(".") if obj is not None else ():
            obj = getattr(obj, part, None)
        if not isinstance(obj, type) or not all(hasattr(obj, a) for a in ("ask", "tell", "set_state")):
            raise ValueError(
                f"{name}: strategy.class: {strat['class']} is not a strategy class of an imported module; "
                "import the module that defines it, or pass the class or an instance as strategy="
            )
        return obj

    # ------------------------------------------------------------------ SB3's parameter API
    def get_parameters(self) -> dict[str, dict[str, Any]]:
        """SB3's ``get_parameters``: ``{"policy": {"mean", "cov"}, "strategy": {its arrays, "state"}}``.

        ``strategy`` holds the strategy's state arrays plus, under ``"state"``, the JSON part of its state
        (counters, generator state) — as SB3's optimizer ``state_dict`` mixes tensors and plain values.
        Copies, so changing them changes nothing until :meth:`set_parameters`.
        """
        data, arrays = self._strategy_state()
        if STATE_KEY in arrays:
            raise TypeError(f"{type(self.strategy).__name__} has an array named {STATE_KEY!r}")
        policy = {"mean": np.array(self.policy.mean), "cov": np.array(self.policy.cov)}
        strategy: dict[str, Any] = {k: np.array(v) for k, v in arrays.items()}
        strategy[STATE_KEY] = copy.deepcopy(data)
        return {"policy": policy, "strategy": strategy}

    def set_parameters(
        self,
        load_path_or_dict: PathOrFile | Mapping[str, Any],
        exact_match: bool = True,
        device: Any = "auto",
    ) -> None:
        """SB3's ``set_parameters`` from :meth:`get_parameters`'s dict or from a model file.

        ``exact_match=True`` needs every entry of :meth:`get_parameters`; with False only the given ones
        change. ``policy`` arrays set the strategy's ``mean``/``cov`` (a strategy whose policy follows
        from more state, e.g. CMA-ES, refuses a policy its state does not reproduce: set its ``strategy``
        entries instead). Bad values raise a ``ValueError`` naming them and leave the model unchanged.
        ``device`` is accepted and ignored, as SB3 does on the CPU.
        """
        del device
        name = "set_parameters"
        if isinstance(load_path_or_dict, Mapping):
            params = {k: dict(v) for k, v in load_path_or_dict.items() if isinstance(v, Mapping)}
            if len(params) != len(load_path_or_dict):
                raise ValueError("set_parameters: the dict must map 'policy'/'strategy' to dicts")
        else:
            name = describe(load_path_or_dict)
            data, file_arrays = read_model_file(load_path_or_dict)
            strategy = {k[9:]: v for k, v in file_arrays.items() if k.startswith("strategy.")}
            policy = {k: strategy[k] for k in ("mean", "cov") if k in strategy}
            params = {"policy": policy, "strategy": {**strategy, STATE_KEY: data["strategy"]["state"]}}
        self._apply_parameters(name, params, exact_match)

    def _apply_parameters(
        self, name: str, params: Mapping[str, Mapping[str, Any]], exact_match: bool
    ) -> None:
        """With the strategy's ``state`` given, its arrays replace the current ones (their set may differ,
        e.g. CMA-ES before and after its first update); without it, they are merged into them."""
        current = self.get_parameters()
        old_data = current["strategy"].pop(STATE_KEY)
        given = dict(params.get("strategy", {}))
        full = STATE_KEY in given
        unknown = sorted(set(params) - set(current)) + sorted(
            f"policy.{k}" for k in set(params.get("policy", {})) - set(current["policy"])
        )
        if not full:
            unknown += sorted(f"strategy.{k}" for k in set(given) - set(current["strategy"]))
        if unknown:
            raise ValueError(f"{name}: unknown parameter(s) {unknown}; expected {self._parameter_names()}")
        missing = sorted(f"policy.{k}" for k in set(current["policy"]) - set(params.get("policy", {})))
        if exact_match and (missing or not full):
            missing += [] if full else ["strategy.state"]
            raise ValueError(f"{name}: missing parameter(s) {missing} (exact_match=True)")
        data = given.pop(STATE_KEY, old_data)
        if not isinstance(data, Mapping):
            raise ValueError(f"{name}: strategy.state must be a mapping, got {type(data).__name__}")
        arrays = {**({} if full else current["strategy"]), **given, **params.get("policy", {})}
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        check_strategy_arrays(name, arrays, current["strategy"], self.state.init_mean.size)
        try:
            with field_errors(name, "strategy"):
                self.strategy.set_state(copy.deepcopy(dict(data)), arrays)
            for key, value in params.get("policy", {}).items():
                if not np.allclose(getattr(self.policy, key), value, rtol=1e-9, atol=1e-12):
                    raise ValueError(
                        f"{name}: policy.{key}: {type(self.strategy).__name__} derives its policy from its "
                        "state; set its 'strategy' entries instead"
                    )
        except ValueError:
            self.strategy.set_state(old_data, current["strategy"])  # leave the model as it was
            raise

    def _parameter_names(self) -> list[str]:
        return [f"{group}.{key}" for group, entries in self.get_parameters().items() for key in entries]


def state_record(state: TrainerState) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The trainer's part of a model file: its ``data.json`` entries, in the order files have always had
    them (``strategy`` holds only ``params``: the strategy's own entries are the caller's), and its arrays.
    Every field of :class:`TrainerState` is here; :meth:`TrainerPersistence.load` (the settings and the
    initial arrays) and :func:`restore_progress` (the rest) read them back."""
    data = {
        "strategy": {"params": state.strategy_params},
        "hyperparameters": {key: getattr(state, key) for key in SETTINGS},
        "env_id": state.env_id,
        "num_timesteps": state.num_timesteps,
        "n_updates": state.n_updates,
        "predict_rng": state.predict_rng.bit_generator.state,
    }
    return data, {"init_mean": state.init_mean, "init_std": state.init_std}


def restore_progress(name: str, state: TrainerState, data: Mapping[str, Any]) -> None:
    """Put a file's progress into the state of a model just built from its settings: the counters (their
    range checked by :func:`trainers.save_util.check_data`), ``predict``'s generator (in place, its state
    checked) and the env id (checked; it names the env only when the model's own env has none)."""
    state.num_timesteps = int(data["num_timesteps"])
    state.n_updates = int(data["n_updates"])
    with field_errors(name, "data.json"):
        restore_generator(state.predict_rng, data["predict_rng"], "predict_rng")
    saved_id = data.get("env_id")
    if saved_id is not None:
        _check_env_id(name, saved_id)
    if state.env_id is None and isinstance(saved_id, str):
        state.env_id = saved_id


def _saved_settings(name: str, hyperparameters: Mapping[str, Any]) -> dict[str, Any]:
    """A file's trainer settings: those :meth:`TrainerPersistence.save` writes, without what the caller
    chooses (:data:`CALLER_CHOOSES`); any other key is refused naming it."""
    unknown = sorted(set(hyperparameters) - SAVED_HYPERPARAMETERS - CALLER_CHOOSES)
    if unknown:
        raise ValueError(
            f"{name}: hyperparameters.{unknown[0]}: not a saved trainer setting "
            f"(a model file holds {', '.join(sorted(SAVED_HYPERPARAMETERS))})"
        )
    return {k: v for k, v in hyperparameters.items() if k not in CALLER_CHOOSES}


def _check_env_id(name: str, env_id: Any) -> None:
    """A saved env id is a string; ``module:id`` only when ``module`` is imported (making the env would
    import it, and a model file never makes Python import a module)."""
    if not isinstance(env_id, str) or len(env_id) > 200:
        raise ValueError(f"{name}: env_id: must be a Gymnasium id string, got {str(env_id)[:60]!r}")
    module = env_id.partition(":")[0] if ":" in env_id else None
    if module is not None and module not in sys.modules:
        raise ValueError(
            f"{name}: env_id: {env_id!r} names the module {module!r}, which is not imported; a model file "
            "never imports a module (import it first, or pass env=)"
        )


def _class_path(strategy: Any) -> str:
    """``module:qualname`` of the strategy's class; of a restarting strategy, its runs' class (it is
    rebuilt from that class and its parameters, ``restarts`` among them)."""
    kind = type(strategy.strategy if isinstance(strategy, Restarts) else strategy)
    return f"{kind.__module__}:{kind.__qualname__}"
