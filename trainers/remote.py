"""Rollouts on Ray actors: each actor owns one env; θ batches go out, returns come back.

Episodic policy search is embarrassingly parallel over the N rollouts of an update, so one ``learn()`` can
use a whole cluster: :class:`RayActors` starts ``K`` actors (``ray.init()`` joins ``RAY_ADDRESS`` or the
cluster ``ray.init(address=...)`` already connected to; otherwise it starts a local Ray with ``K`` CPUs),
each making its own copy of the env, and hands them chunks of a batch as they become free (a slow
episode on one actor does not hold the others). Results are put back in row order.

Two kinds of work, one per kind of env:

* :class:`RayJobRunner`, for the episodic wrapper of a Gymnasium env (:class:`envs.wrappers.EpisodicWrapper`):
  the wrapper still draws the episode seeds and freezes the observation normalisation, and merges the
  visited states afterwards in row order; the actors only run whole episodes (``(θ, seeds, scale)`` in,
  :class:`envs.wrappers.RolloutResult` out). Every number is therefore the same as in-process.
* :class:`RayBatchEvaluator`, for the project's own tasks (2-D, WAM): each actor calls its env's
  ``evaluate_batch`` on a chunk. These tasks are deterministic in θ, so the numbers are the same too.

A dead actor (its process or node lost) is replaced and its chunk run again once; a second death of the
same chunk is a ``RuntimeError`` naming the chunk. An exception raised by the env itself is re-raised as
it is: running it again would fail again.

This module imports only gymnasium, numpy and :mod:`envs`, so the actors start without torch.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import dreps_gym  # noqa: F401  (registers the ids, also in a fresh actor)
from envs.policies import Policy
from envs.wrappers import Job, RolloutResult, RolloutWorker

RAY_HINT = 'rollout_backend="ray" needs Ray: pip install "dreps-gym[ray]"'
#: Chunks per actor and batch: more chunks balance uneven episode lengths, fewer save round trips.
CHUNKS_PER_ACTOR = 4
#: Seconds an actor may take to start and make its env; longer means the cluster has no CPU for it.
START_TIMEOUT = 120.0


class _EnvActor:
    """The body of one Ray actor: an env made from its id, running episodes or batches on request."""

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any], seed: int | None) -> None:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        self.env = gym.make(env_id, **dict(env_kwargs))
        self.env.reset(seed=seed)
        self.worker: RolloutWorker | None = None

    def set_policy(self, policy: Policy, max_steps: int) -> None:
        self.worker = RolloutWorker(self.env)
        self.worker.policy, self.worker.max_steps = policy, max_steps

    def run_jobs(self, jobs: Sequence[Job]) -> list[RolloutResult]:
        assert self.worker is not None, "set_policy first"
        self.worker.jobs = tuple(jobs)
        return self.worker.run_jobs()

    def evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rewards, info = self.env.unwrapped.evaluate_batch(thetas)
        return np.asarray(rewards, dtype=np.float64), dict(info)

    def pid(self) -> int:
        return os.getpid()


def ray_module() -> Any:
    """``ray``, initialised: the cluster already connected to, ``RAY_ADDRESS``, or a local Ray."""
    try:
        import ray
    except ImportError as err:
        raise ImportError(RAY_HINT) from err
    return ray


class RayActors:
    """``K`` actors owning one env each; :meth:`map` runs a method over chunks, in order, with retries."""

    def __init__(
        self,
        n_workers: int,
        env_id: str,
        env_kwargs: Mapping[str, Any],
        seed: int | None,
        setup: Callable[[Any], Any] | None = None,
    ) -> None:
        self.ray = ray_module()
        if not self.ray.is_initialized():
            address = os.environ.get("RAY_ADDRESS")
            self.ray.init(
                address=address, num_cpus=None if address else n_workers, include_dashboard=False,
                log_to_driver=False,
            )  # fmt: skip
        cpus = self.ray.cluster_resources().get("CPU", 0)
        if cpus < n_workers:
            raise ValueError(f"rollout_workers={n_workers} but the Ray cluster has {cpus:g} CPUs")
        self._actor_class = self.ray.remote(num_cpus=1, max_restarts=0)(_EnvActor)
        self._args = (env_id, dict(env_kwargs), seed)
        self._setup = setup
        self.actors: list[Any] = []
        self.actors = [self._start() for _ in range(n_workers)]

    def _start(self) -> Any:
        """A new actor, ready (its env made): a clear error instead of waiting forever for a CPU."""
        from ray.exceptions import GetTimeoutError

        actor = self._actor_class.remote(*self._args)
        ready = self._setup(actor) if self._setup is not None else actor.pid.remote()
        try:
            self.ray.get(ready, timeout=START_TIMEOUT)
        except GetTimeoutError:
            self.ray.kill(actor)
            raise RuntimeError(
                f"a Ray rollout actor did not start within {START_TIMEOUT:g} s: no free CPU for it in the "
                f"cluster ({self.ray.available_resources().get('CPU', 0):g} free, {len(self.actors)} actors "
                "of this run started); close other trainers' envs or lower rollout_workers"
            ) from None
        return actor

    def map(self, method: str, chunks: Sequence[Any]) -> list[Any]:
        """``actor.method(chunk)`` for every chunk, each actor taking the next chunk when it is free."""
        from ray.exceptions import RayActorError, RayTaskError

        results: list[Any] = [None] * len(chunks)
        pending = list(range(len(chunks)))[::-1]
        retried: set[int] = set()
        running: dict[Any, tuple[int, int]] = {}  # ref -> (chunk, actor slot)
        free = list(range(len(self.actors)))
        while pending or running:
            while pending and free:
                index, slot = pending.pop(), free.pop()
                ref = getattr(self.actors[slot], method).remote(chunks[index])
                running[ref] = (index, slot)
            ready, _ = self.ray.wait(list(running), num_returns=1)
            for ref in ready:
                index, slot = running.pop(ref)
                try:
                    results[index] = self.ray.get(ref)
                except RayTaskError as err:  # the env raised: not a death, do not run it again
                    cause = err.cause if isinstance(err.cause, BaseException) else None
                    raise (cause or RuntimeError(str(err))) from err
                except RayActorError as err:
                    if index in retried:
                        raise RuntimeError(
                            f"a Ray rollout worker died twice running chunk {index} of {len(chunks)} "
                            f"(rows of the batch); giving up: {err}"
                        ) from err
                    retried.add(index)
                    pending.append(index)
                    self.actors[slot] = self._start()
                free.append(slot)
        return results

    def close(self) -> None:
        for actor in self.actors:
            self.ray.kill(actor)
        self.actors = []


def chunked(items: Sequence[Any], n_workers: int) -> list[Sequence[Any]]:
    """Contiguous chunks, about :data:`CHUNKS_PER_ACTOR` per worker."""
    size = max(1, math.ceil(len(items) / (n_workers * CHUNKS_PER_ACTOR)))
    return [items[start : start + size] for start in range(0, len(items), size)]


class RayJobRunner:
    """The episodic wrapper's job runner (``EpisodicWrapper.job_runner``): episodes on Ray actors."""

    def __init__(self, wrapper: Any, n_workers: int, seed: int | None) -> None:
        spec = wrapper.inner_spec
        if spec is None:
            raise ValueError('rollout_backend="ray" needs an underlying env made by gym.make (its spec)')
        kwargs = {**spec.kwargs, **wrapper.env_kwargs}
        policy, max_steps = wrapper.policy, wrapper.max_steps
        self.n_workers = n_workers
        self.actors = RayActors(
            n_workers, spec.id, kwargs, seed, setup=lambda actor: actor.set_policy.remote(policy, max_steps)
        )

    def __call__(self, jobs: list[Job]) -> list[RolloutResult]:
        if not jobs:
            return []
        return [r for chunk in self.actors.map("run_jobs", chunked(jobs, self.n_workers)) for r in chunk]

    def close(self) -> None:
        self.actors.close()


class RayBatchEvaluator:
    """The batched path of a project task, split over Ray actors (deterministic tasks: same numbers)."""

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any], n_workers: int, seed: int | None) -> None:
        self.n_workers = n_workers
        self.actors = RayActors(n_workers, env_id, env_kwargs, seed)

    def evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        chunks = [np.asarray(c) for c in chunked(np.asarray(thetas), self.n_workers)]
        return merge_batches(self.actors.map("evaluate_batch", chunks) if chunks else [])

    def close(self) -> None:
        self.actors.close()


def merge_batches(
    results: Sequence[tuple[np.ndarray, Mapping[str, np.ndarray]]],
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Rewards and info of consecutive chunks as one batch (info keys every chunk has)."""
    if not results:
        return np.zeros(0), {}
    rewards = np.concatenate([np.asarray(r, dtype=np.float64) for r, _ in results])
    keys = set.intersection(*(set(info) for _, info in results))
    return rewards, {key: np.concatenate([np.asarray(i[key]) for _, i in results]) for key in sorted(keys)}
