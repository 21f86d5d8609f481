"""Trainers and strategies: the SB3-style :class:`EpisodicTrainer` and the ask/tell strategies.

Layers, each importing only those below it (``docs/architecture.md``; checked by ``lint-imports``):
:mod:`trainers.cli` → :mod:`trainers.experiments` (configs, comparisons, benchmarks, plots, replay) →
the trainer (:mod:`trainers.trainer` with :mod:`~trainers.arguments`, :mod:`~trainers.rollouts`,
:mod:`~trainers.persistence`, :mod:`~trainers.save_util`, :mod:`~trainers.callbacks`) →
:mod:`trainers.strategies` → :mod:`envs` → :mod:`dreps_gym`.

Imports are lazy on purpose: ``from trainers.strategies import make_strategy`` (numpy only) must not pull
in torch and stable-baselines3, which only the trainer classes need. ``from trainers import DREPS``
imports :mod:`trainers.trainer` (and SB3) on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module that defines it
_LAZY: dict[str, str] = {
    "EpisodicTrainer": "trainers.trainer",
    "REPS": "trainers.trainer",
    "NDREPS": "trainers.trainer",
    "NREPS": "trainers.trainer",
    "DREPS": "trainers.trainer",
    "PolicyImageCallback": "trainers.callbacks",
    "RolloutProgressBar": "trainers.callbacks",
    "Strategy": "trainers.strategies",
    "make_strategy": "trainers.strategies",
    "STRATEGIES": "trainers.strategies",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    """Import the defining module on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'trainers' has no attribute {name!r}")
    from dreps_gym.extras import extra_hint  # here: ``import trainers.cli`` stays standard-library only

    with extra_hint(f"from trainers import {name}"):
        value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
