"""Trainers and strategies: the SB3-style :class:`EpisodicTrainer` and the ask/tell strategies.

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
    "Strategy": "trainers.base_strategy",
    "make_strategy": "trainers.strategies",
    "STRATEGIES": "trainers.strategies",
    "load_config": "trainers.config",
    "ConfigError": "trainers.config",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    """Import the defining module on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'trainers' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
