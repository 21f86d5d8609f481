"""``dreps-gym evaluate MODEL``: a saved policy's score, as every table of the project scores it.

The policy mean of the model runs ``--n-episodes`` evaluation episodes (default 100) with no rendering,
and the command prints the mean return, its standard deviation and the 95 % interval of the mean. On a
step env behind the episodic wrapper the episodes are :mod:`envs.evaluation`'s: seeds fixed by
``--seed`` in a range training never draws, the saved observation normaliser frozen, the unshaped return.
The project's parameter-space tasks (the 2-D task, the WAM arm) score the mean by its reward, repeated
``--n-episodes`` times (the same number each time on these deterministic tasks).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dreps_gym.validation import check_count
from envs.evaluation import N_FINAL_EPISODES, Evaluation


def evaluate(
    model_path: str | Path, n_episodes: int = N_FINAL_EPISODES, seed: int = 0, env_id: str | None = None
) -> tuple[str, dict[str, Any], Evaluation]:
    """The task id of the model at ``model_path``, its ``gym.make`` options and its policy mean's score."""
    import gymnasium as gym

    from envs.evaluation import evaluate_theta, is_step_task
    from trainers.experiments.replay import task_of
    from trainers.rollouts import importable_id
    from trainers.trainer import EpisodicTrainer

    n_episodes = check_count(n_episodes, "n_episodes", 1, 100_000)
    seed = check_count(seed, "seed", 0)
    task, kwargs = task_of(EpisodicTrainer.load(model_path), env_id, None)
    env = gym.make(importable_id(task), **kwargs)
    try:
        # with the env, load puts the saved observation normaliser back; the episodes run here
        model = EpisodicTrainer.load(model_path, env=env, rollout_backend="local")
        mean = np.asarray(model.policy.mean, dtype=np.float64)
        wrapper = env.unwrapped
        if is_step_task(wrapper):
            return task, kwargs, evaluate_theta(wrapper, mean, n_episodes, seed)
        rewards, _ = wrapper.evaluate_batch(np.repeat(mean[None, :], n_episodes, axis=0))
        return task, kwargs, Evaluation(np.asarray(rewards, dtype=np.float64), 0)
    finally:
        env.close()


def format_evaluation(task: str, kwargs_env: str | None, result: Evaluation) -> str:
    """One line: what was scored and its score."""
    name = f"{kwargs_env} (episodic wrapper)" if kwargs_env else task
    return f"{name}, policy mean: return {result.summary()}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``evaluate`` subcommand's arguments."""
    parser.add_argument("model", help="a model.zip written by train (or its run folder)")
    parser.add_argument(
        "--n-episodes",
        type=int,
        default=N_FINAL_EPISODES,
        help=f"evaluation episodes (default {N_FINAL_EPISODES})",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="fixes the evaluation episodes' seeds (default 0)"
    )
    parser.add_argument("--env", help="the task's Gymnasium id, if the model file does not tell")


def run(args: argparse.Namespace) -> int:
    """Run ``evaluate`` from parsed arguments; a bad argument is a ``ValueError`` (exit 2 in the CLI)."""
    from trainers.experiments.replay import model_file

    path = model_file(args.model, "evaluate")
    task, kwargs, result = evaluate(path, args.n_episodes, args.seed, args.env)
    print(format_evaluation(task, kwargs.get("env_id"), result))
    return 0
