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
#: Counters (a trainer's ``num_timesteps`` and ``n_updates``, a strategy's ``n_updates``, CMA-ES's
#: iteration and evaluation counts, the observation normaliser's ``count``): 2⁵³, the largest integer
#: float64 holds exactly and far inside TensorBoard's int64 steps. ``learn`` refuses a budget past it.
MAX_COUNT = 2**53
#: KL-guard halvings of ν_min and ξ (``max_backtracks``): 0.5⁶⁴ ≈ 5·10⁻²⁰ already leaves nothing to halve.
MAX_HALVINGS = 64
#: The KL bounds of an update, in nats: ε (``epsilon``), and DREPS' ξ and χ (``xi``, ``chi``): past 10³
#: the dual's terms leave float64 (ε = 10¹⁵⁴ and χ = 10³⁰⁸ overflowed the solver) and nothing is bounded in
#: any useful sense (the paper uses ε of 0.5–1, ξ = 5).
MAX_KL = 1e3
#: Eq. (4)'s weight ρ of the reward feature against the policy's spread (default 10/D): at most 10⁶
#: policy standard deviations. Past it the features' squares leave float64.
MAX_RHO = 1e6
#: The offset τ of the low-reward value 1/(r̃ + τ) (r̃ in [0, 1], default 0.1): within [10⁻¹², 10¹²].
#: Below, 1/τ leaves float64 at τ = 5·10⁻³²⁴; above, every value is the same to float64.
TAU_RANGE = (1e-12, 1e12)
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
