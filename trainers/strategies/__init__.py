"""Ask/tell strategies (pycma's shape): they propose parameter vectors and learn from their rewards.

A strategy knows nothing about environments; the trainer (:mod:`trainers.trainer`) or any loop of your
own owns the rollouts. One module per method:

* :mod:`~trainers.strategies.base`: the :class:`Strategy` interface every strategy implements;
* :mod:`~trainers.strategies.reps`: REPS (the paper's baseline), with sample reuse and the KL guard;
* :mod:`~trainers.strategies.dreps`: DREPS and nDREPS (repulsive and attractive clusters);
* :mod:`~trainers.strategies.restarts`: IPOP restarts, a controller around any of them;
* :mod:`~trainers.strategies.cmaes`: pycma's CMA-ES behind the same interface (``baselines`` extra);
* :mod:`~trainers.strategies.cmaes_lib`: LRA-CMA-ES and sep-CMA-ES of the ``cmaes`` package (``cmaes``
  extra);
* :mod:`~trainers.strategies.random_search`: random search, the floor to beat.

Importing this package never imports torch, SB3 or an environment; ``cma`` is imported only when a
CMA-ES strategy is built, and ``cmaes`` only when an ``lra-cma`` or ``sep-cma`` strategy is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trainers.strategies.base import Strategy, StrategyState
from trainers.strategies.cmaes import CMAES
from trainers.strategies.cmaes_lib import LRACMA, SepCMA
from trainers.strategies.dreps import DREPS, NDREPS
from trainers.strategies.random_search import RandomSearch
from trainers.strategies.reps import REPS
from trainers.strategies.restarts import Restarts, restarting

#: Registry of built-in strategies; ``"nreps"`` is the paper's other spelling of nDREPS. ``cmaes`` needs
#: the ``cma`` package (the ``baselines`` extra), ``lra-cma`` and ``sep-cma`` the ``cmaes`` package (the
#: ``cmaes`` extra), each imported only when such a strategy is built.
STRATEGIES: dict[str, type[Strategy]] = {
    "reps": REPS,
    "ndreps": NDREPS,
    "nreps": NDREPS,
    "dreps": DREPS,
    "cmaes": CMAES,
    "lra-cma": LRACMA,
    "sep-cma": SepCMA,
    "random": RandomSearch,
}

__all__ = [
    "CMAES", "DREPS", "LRACMA", "NDREPS", "REPS", "STRATEGIES", "RandomSearch", "Restarts", "SepCMA",
    "Strategy", "StrategyState", "make_strategy",
]  # fmt: skip


def make_strategy(
    name: str, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any
) -> Strategy:
    """Build a registered strategy by name: ``"reps"``, ``"ndreps"``/``"nreps"``, ``"dreps"``, ``"cmaes"``,
    ``"lra-cma"``, ``"sep-cma"``, ``"random"``. With ``restarts`` > 0 it comes wrapped in the restart
    controller (:class:`~trainers.strategies.restarts.Restarts`)."""
    key = str(name).lower()
    if key not in STRATEGIES:
        raise ValueError(f"unknown strategy name {name!r}; choose from {sorted(STRATEGIES)}")
    return restarting(STRATEGIES[key], mean, cov, seed, params)
