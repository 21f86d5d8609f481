"""The documented upper bounds on every size a user, a config or a model file can ask for.

A count is only as safe as the largest value it accepts: ``n_optima=10**9`` or ``popsize=1e9`` is a
valid positive integer that asks for gigabytes before any check could run, and a model file can claim
any of them. Each bound below is far above what any measured run uses, and low enough that the memory
it implies is allocatable on a laptop. Constructors, ``ask``, config validation and the model-file reader
all refuse values past them with a ``ValueError`` that names the argument or field
(``docs/guarantees.md`` lists them).
"""

from __future__ import annotations

import math

#: Policy parameters D (a strategy's dimension, an env's ``dim``, a policy's ``n_params``). A full
#: covariance at this D is 800 MB.
MAX_DIM = 10_000
#: Samples per update: ``n_rollouts``, ``ask(n)``, a CMA-ES ``popsize``, and the population an IPOP
#: restart grows to (growth stops here).
MAX_POPULATION = 100_000
#: Earlier rollouts a strategy keeps for reuse (``n_reuse``, also after IPOP growth).
MAX_REUSE = 100_000
#: IPOP restarts (``restarts``).
MAX_RESTARTS = 1_000
#: Population growth factor per restart (``incpopsize``).
MAX_INCPOPSIZE = 100.0
#: Optima of the multi-modal task (``n_optima``).
MAX_OPTIMA = 1_000
#: Policy updates of a config (``updates``) and rollouts of one ``learn`` call.
MAX_UPDATES = 10**9
#: Seeds of one comparison, and environment copies of one trainer or vector env.
MAX_SEEDS = 100_000
MAX_ENVS = 1_024
#: Episodes per θ and steps per episode of the episodic wrapper, and its basis functions per action.
MAX_EPISODES = 10_000
MAX_EPISODE_STEPS = 10_000_000
MAX_BASIS = 1_000
#: Rollout workers of one trainer or episodic wrapper (``rollout_workers``, the wrapper's
#: ``num_workers``): each is a process with its own env (or a Ray actor), and a vector worker holds about
#: 3.3 open files of this process (52 for 16 workers on Pendulum-v1), so 128 of them stay well within the
#: usual limit of 1,024; 10**6 workers ended in "Too many open files" after starting thousands of
#: processes. The batches of the measured runs (N <= 100) keep far fewer workers busy.
MAX_WORKERS = 128
#: Seconds one rollout (one θ: its ``n_episodes`` episodes) may take on a worker by default
#: (``rollout_timeout``); a worker that takes longer is stopped, and its θ and env are named.
DEFAULT_ROLLOUT_TIMEOUT = 600.0


def grown(value: int, factor: float, times: int, limit: int) -> int:
    """``int(value · factor**times)`` as IPOP grows a population, never past ``limit``.

    Computed in logarithms, so that a large ``times`` neither overflows a float nor builds a huge
    integer; below the limit the result is the same as the direct product.
    """
    growing = value > 0 and times > 0 and factor > 1.0
    if growing and math.log(value) + times * math.log(factor) >= math.log(limit):
        return limit
    return min(int(value * factor**times), limit)
