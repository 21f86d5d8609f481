"""Scoring a policy as users score it: the mean return over many episodes on seeds training never sees.

One episode of a noisy task says little about a policy: on Reacher-v5 the zero policy returns between −3
and −17 from one start to the next (mean −12, sd 5), so a curve of single-episode scores crosses a
threshold on a lucky start long before the policy is good. Every score the project reports for a step
env (the ``eval_*`` columns of ``curves.csv``, ``eval/mean_return`` in TensorBoard, the ``evaluate``
command, the Gymnasium table) therefore comes from :func:`evaluate_theta` or :func:`evaluate_controller`:

* ``n_episodes`` episodes (10 during training, 100 for a final score), each started with
  ``reset(seed=s)`` for a seed ``s`` of :func:`evaluation_seeds`;
* those seeds lie in ``[2**31, 2**32)``, a range the training batches never draw from (their episode
  seeds are below ``2**31 - 1``), and they are fixed by the run's seed: every evaluation of a run uses the
  same starts, so a change in the score is a change of the policy, and the first ``k`` seeds of a longer
  evaluation are the ``k`` of a shorter one;
* the observation normaliser of the linear policy is frozen while evaluating (used, never updated), and
  the env's random stream is left alone: a run's training is bit-identical with and without evaluations,
  and the evaluation episodes are not charged to its training budget.

Baselines that are not a θ of the wrapper (ARS' agent, EvoTorch's network) are scored by
:func:`evaluate_controller` on the same seeds and the same unshaped return.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dreps_gym.validation import check_count

#: Evaluation episode seeds start here; training episode seeds are drawn from ``[0, 2**31 - 1)``.
EVAL_SEED_START = 2**31
#: Episodes per evaluation while training (SB3's ``EvalCallback`` default is 5; 10 halves the variance).
N_EVAL_EPISODES = 10
#: Episodes of a final score (``evaluate``'s default and the last point of every Gymnasium run).
N_FINAL_EPISODES = 100
_SPAN = 2**31
_MAX_EVAL_EPISODES = 100_000


@dataclass(frozen=True)
class Evaluation:
    """Returns of one policy over ``n_episodes`` evaluation episodes, and the env steps they took."""

    returns: np.ndarray
    env_steps: int

    @property
    def n_episodes(self) -> int:
        return int(self.returns.size)

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        """The spread of the episode returns (population sd, as SB3's ``evaluate_policy`` reports it)."""
        return float(np.std(self.returns))

    def interval(self, level: float = 0.95) -> tuple[float, float]:
        """Student-t interval of the mean return (degenerate for a single episode)."""
        from scipy import stats

        n = self.n_episodes
        if n < 2:
            return self.mean, self.mean
        half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * float(np.std(self.returns, ddof=1)) / math.sqrt(n)
        return self.mean - half, self.mean + half

    def summary(self) -> str:
        """``mean ± sd over n episodes (95 % interval [lo, hi])``: one line for a person."""
        low, high = self.interval()
        return (
            f"{self.mean:.6g} ± {self.std:.3g} over {self.n_episodes} episodes "
            f"(95 % interval of the mean [{low:.6g}, {high:.6g}])"
        )


def evaluation_seeds(run_seed: int | None, n_episodes: int) -> np.ndarray:
    """The ``n_episodes`` evaluation episode seeds of the run seeded ``run_seed`` (None counts as 0).

    Consecutive seeds from an offset the run seed fixes, wrapped inside ``[2**31, 2**32)``: disjoint
    from every training seed, different between runs, and nested (a run's 10 are the first of its 100).
    """
    n_episodes = check_count(n_episodes, "n_eval_episodes", 1, _MAX_EVAL_EPISODES)
    seed = 0 if run_seed is None else check_count(run_seed, "seed", 0)
    offset = int(np.random.default_rng([seed, 0xE7A1]).integers(0, _SPAN))
    return EVAL_SEED_START + (offset + np.arange(n_episodes, dtype=np.int64)) % _SPAN


def evaluate_theta(wrapper: Any, theta: np.ndarray, n_episodes: int, run_seed: int | None) -> Evaluation:
    """Score the policy at ``θ`` of an :class:`envs.wrappers.EpisodicWrapper` (module doc)."""
    returns, steps = wrapper.episode_returns(theta, evaluation_seeds(run_seed, n_episodes))
    return Evaluation(returns, steps)


def evaluate_controller(
    wrapper: Any, act: Callable[[np.ndarray, int], np.ndarray], n_episodes: int, run_seed: int | None
) -> Evaluation:
    """Score any controller ``act(obs, t)`` on the wrapper's step env, on the same seeds as θ would be."""
    from envs.wrappers import run_episodes

    seeds = [int(seed) for seed in evaluation_seeds(run_seed, n_episodes)]
    result = run_episodes(wrapper.inner, act, seeds, wrapper.max_steps)
    return Evaluation(np.asarray(result.returns, dtype=np.float64), result.env_steps)


def is_step_task(env: Any) -> bool:
    """True for an episodic wrapper over a step env: the tasks whose score needs many episodes."""
    from envs.wrappers import EpisodicWrapper

    return isinstance(getattr(env, "unwrapped", env), EpisodicWrapper)
