"""The trainer's saved state: one object, and the one list of what a model file holds of the trainer.

:class:`TrainerState` holds exactly the trainer's part of a model file: the settings saved under
``hyperparameters``, the initial policy and the strategy's parameters it was built from, and the
progress (env id, counters, ``predict``'s generator). :class:`trainers.trainer.EpisodicTrainer` owns one
as ``model.state`` and reads and writes its fields there; :mod:`trainers.persistence` turns it into
``data.json`` and ``arrays.npz`` and back. Beside it a model file holds what others own: the strategy's
state (its ``get_state``) and the env's observation normaliser. What a file never holds stays on the
trainer: the caller's choices (``tensorboard_log``, ``rollout_timeout``) and what one ``learn`` call
needs (the logger, the budget, the timers).

The public attributes SB3 users read (``model.num_timesteps``, ``model.seed``, ...) are
:class:`InState` views of these fields, so ``model.seed`` and ``model.state.seed`` are one value.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Generic, Protocol, TypeVar, overload

import numpy as np

#: Marks the fields saved under ``data.json``'s ``hyperparameters`` (the constructor's own arguments,
#: checked by it when a file is loaded).
_SETTING = {"setting": True}


@dataclass(kw_only=True, eq=False)
class TrainerState:
    """Everything of the trainer that a model file holds, and nothing else.

    The settings are checked by the trainer's constructor (a loaded file's go through it too); the
    progress fields are restored after construction by :mod:`trainers.persistence`, which checks them.
    """

    # settings (data.json "hyperparameters"), in the order files hold them
    n_rollouts: int = field(metadata=_SETTING)
    seed: int | None = field(metadata=_SETTING)
    verbose: int = field(metadata=_SETTING)
    n_envs: int = field(metadata=_SETTING)
    log_policy_mean: bool = field(metadata=_SETTING)
    image_interval: int = field(metadata=_SETTING)
    env_kwargs: dict[str, Any] = field(metadata=_SETTING)
    rollout_backend: str = field(metadata=_SETTING)
    rollout_workers: int = field(metadata=_SETTING)
    # what the strategy was built from (arrays.npz "init_mean"/"init_std"; data.json "strategy.params"):
    # empty arrays only while the trainer is built, until the env fixes the policy's dimension
    init_mean: np.ndarray
    init_std: np.ndarray
    strategy_params: dict[str, Any]
    # progress (data.json, top level)
    env_id: str | None = None
    num_timesteps: int = 0
    n_updates: int = 0
    predict_rng: np.random.Generator


#: The names of the settings a model file holds under ``hyperparameters`` (any other key is refused).
SETTINGS: tuple[str, ...] = tuple(f.name for f in fields(TrainerState) if f.metadata.get("setting"))

T = TypeVar("T")


class _Owner(Protocol):
    state: TrainerState


class InState(Generic[T]):
    """A trainer attribute that is a field of its :class:`TrainerState`: ``model.x`` reads and writes
    ``model.state.x``, so the public attributes of SB3's API stay while the state is one object."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> InState[T]: ...

    @overload
    def __get__(self, obj: _Owner, owner: type | None = None) -> T: ...

    def __get__(self, obj: _Owner | None, owner: type | None = None) -> InState[T] | T:
        if obj is None:
            return self
        value: T = getattr(obj.state, self._name)
        return value

    def __set__(self, obj: _Owner, value: T) -> None:
        setattr(obj.state, self._name, value)
