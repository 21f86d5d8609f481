"""How the trainer turns a batch of parameter vectors into rewards: the env and its evaluation paths.

One rollout is one step of a parameter-space episodic env. :func:`wrap_env` makes the ``VecEnv`` that
SB3's callbacks see from whatever the user passed, and :func:`make_evaluator` picks the fastest way to
evaluate a batch through it:

* :class:`BatchEnvEvaluator`: one in-process env with a batched path (``env.unwrapped.evaluate_batch``,
  every :class:`envs.episodic.EpisodicEnv`): the whole batch in one call;
* :class:`SubprocBatchEvaluator`: a ``SubprocVecEnv`` whose envs all have the batched path: the batch is
  split over the workers, one message each way per worker and update;
* :class:`VecEnvEvaluator`: any other ``VecEnv``, stepped ``num_envs`` rollouts at a time.

Where the rollouts of a batch run is the trainer's ``rollout_backend`` (:data:`ROLLOUT_BACKENDS`), with
``rollout_workers=K``:

* ``"local"``: in this process (or the ``n_envs`` sub-processes of an id), as above;
* ``"vector"``: ``K`` worker processes of this machine: an episodic wrapper's own Gymnasium vector env
  (``vectorization_mode="async"``), else a ``SubprocVecEnv`` of ``K`` copies of the env id;
* ``"ray"``: ``K`` Ray actors, on this machine or a cluster (:mod:`trainers.remote`).

``K`` is at most :data:`dreps_gym.limits.MAX_WORKERS` (128). On the ``vector`` and ``ray`` backends a
worker whose rollout of one θ takes longer than the trainer's ``rollout_timeout`` (default
:data:`dreps_gym.limits.DEFAULT_ROLLOUT_TIMEOUT`, 600 s; a chunk of m θ gets m times that) is stopped
and the error names the env and the θ; a Ray actor is replaced and its chunk run once more first, as for
a dead one. The ``local`` backend runs in this process and cannot be stopped from outside.

A seed gives the same numbers on every backend: the wrapper draws the episode seeds and freezes the
observation normalisation before the batch leaves, and merges the states back in row order.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from dreps_gym.limits import DEFAULT_ROLLOUT_TIMEOUT, MAX_WORKERS
from dreps_gym.registration import check_env_id
from envs.wrappers import EpisodicWrapper
from trainers.remote import RayBatchEvaluator, RayJobRunner, merge_batches

GymLike = str | gym.Env | VecEnv
ROLLOUT_BACKENDS = ("local", "vector", "ray")
#: Workers of the ``vector`` and ``ray`` backends when ``rollout_workers`` is not given.
DEFAULT_ROLLOUT_WORKERS = 2
#: Per-rollout info dicts, as SB3's ``infos``.
Infos = list[dict[str, Any]]


def importable_id(env_id: str) -> str:
    """``module:id`` form of ``env_id``, so a fresh worker process registers the id before making it.

    Gymnasium imports ``module`` when an id reads ``module:id``; plain ids get ``dreps_gym:`` (which
    registers ours and leaves Gymnasium's own ids working). Ids that already name a module are kept.
    """
    return env_id if ":" in env_id else f"dreps_gym:{env_id}"


def env_id_of(env: Any, venv: VecEnv) -> str | None:
    """The Gymnasium id behind ``env`` (an id string, an env with a spec, or a one-env VecEnv)."""
    if isinstance(env, str):
        return env
    inner = env.envs[0] if isinstance(env, DummyVecEnv) and env.num_envs == 1 else env
    spec = getattr(inner, "spec", None)
    return spec.id if spec is not None else None


def is_batch_env(env: gym.Env) -> bool:
    """True if the env evaluates a whole batch of θ in one call."""
    unwrapped = env.unwrapped
    return bool(getattr(unwrapped, "supports_batch", False)) and hasattr(unwrapped, "evaluate_batch")


def workers_have_batch(venv: VecEnv) -> bool:
    """True for a ``SubprocVecEnv`` whose envs all have the batched path."""
    if not isinstance(venv, SubprocVecEnv) or not venv.has_attr("supports_batch"):
        return False
    return all(bool(flag) for flag in venv.get_attr("supports_batch")) and venv.has_attr("evaluate_batch")


def check_rollout_backend(backend: Any, workers: Any, n_envs: int) -> tuple[str, int]:
    """The backend's name and worker count; ``n_envs > 1`` is already a backend of its own."""
    if backend not in ROLLOUT_BACKENDS:
        raise ValueError(f"rollout_backend must be one of {', '.join(ROLLOUT_BACKENDS)}, got {backend!r}")
    if workers is None:
        workers = DEFAULT_ROLLOUT_WORKERS
    if (
        isinstance(workers, bool)
        or not isinstance(workers, (int, np.integer))
        or not 1 <= workers <= MAX_WORKERS
    ):
        raise ValueError(f"rollout_workers must be an integer >= 1 (at most {MAX_WORKERS}), got {workers!r}")
    if backend != "local" and n_envs > 1:
        raise ValueError(f"n_envs={n_envs} and rollout_backend={backend!r} both spread rollouts: use one")
    return str(backend), int(workers)


def wrap_env(
    env: GymLike, n_envs: int, env_kwargs: Mapping[str, Any], backend: str = "local", workers: int = 1
) -> tuple[VecEnv, gym.Env | None, int]:
    """The ``VecEnv`` callbacks see, the env whose batched path is used (or None) and the env count.

    An id is made with ``gym.make`` (``n_envs > 1``, or the ``vector`` backend on a task that is not an
    episodic wrapper: a ``SubprocVecEnv``); a ``gym.Env`` is wrapped in a ``DummyVecEnv``; a ``VecEnv`` is
    used as it is (its ``num_envs`` is the count).
    """
    if isinstance(env, str):
        factory = functools.partial(gym.make, importable_id(check_env_id(env)), **env_kwargs)
        if n_envs > 1:
            return SubprocVecEnv([factory] * n_envs), None, n_envs
        env = factory()
        if backend == "vector" and not isinstance(env.unwrapped, EpisodicWrapper):
            env.close()  # the wrapper has vector workers of its own; other tasks get sub-processes
            return SubprocVecEnv([factory] * workers), None, workers
    if isinstance(env, VecEnv):
        if n_envs not in (1, env.num_envs):
            raise ValueError(f"n_envs={n_envs} but the VecEnv has {env.num_envs} envs")
        inner = env.envs[0] if isinstance(env, DummyVecEnv) and env.num_envs == 1 else None
        return env, inner if inner is not None and is_batch_env(inner) else None, env.num_envs
    if isinstance(env, gym.Env):
        if n_envs > 1:
            raise ValueError("n_envs > 1 needs an env id string (or pass your own VecEnv)")
        return DummyVecEnv([lambda: env]), env if is_batch_env(env) else None, 1
    raise ValueError(f"env must be an id string, a gymnasium.Env or an SB3 VecEnv, got {type(env).__name__}")


def split_info(info: Mapping[str, Any], n: int) -> Infos:
    """Per-rollout info dicts from the batched path's dict of arrays (what SB3's ``infos`` looks like)."""
    columns = {
        key: values.tolist()
        for key, values in info.items()
        if isinstance(values, np.ndarray) and values.shape[:1] == (n,)
    }
    if not columns:
        return [{} for _ in range(n)]
    keys = list(columns)
    return [dict(zip(keys, row, strict=True)) for row in zip(*columns.values(), strict=True)]


class RolloutEvaluator(abc.ABC):
    """Evaluates a batch of parameter vectors: one reward (episode return) per row."""

    @abc.abstractmethod
    def evaluate(self, thetas: np.ndarray, with_infos: bool) -> tuple[np.ndarray, Infos]:
        """Rewards of each row of ``thetas`` and, if ``with_infos``, each rollout's info dict."""


class BatchEnvEvaluator(RolloutEvaluator):
    """The whole batch in one call of the in-process env's ``evaluate_batch``."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env

    def evaluate(self, thetas: np.ndarray, with_infos: bool) -> tuple[np.ndarray, Infos]:
        rewards, info = self.env.unwrapped.evaluate_batch(thetas)
        infos = split_info(info, len(thetas)) if with_infos else []
        return np.asarray(rewards, dtype=np.float64), infos


class SubprocBatchEvaluator(RolloutEvaluator):
    """The batch split over a ``SubprocVecEnv``'s workers, each using its env's batched path.

    All workers run at once: one message each way per worker and update, instead of one per rollout. It
    speaks SB3's worker protocol (the ``env_method`` command), as ``SubprocVecEnv.env_method`` does, but
    with a different chunk for each worker.
    """

    def __init__(self, venv: SubprocVecEnv, timeout: float, env_id: str | None = None) -> None:
        self.venv, self.timeout, self.env_id = venv, timeout, env_id

    def evaluate(self, thetas: np.ndarray, with_infos: bool) -> tuple[np.ndarray, Infos]:
        chunks = np.array_split(thetas, self.venv.num_envs)
        jobs = [
            (remote, chunk) for remote, chunk in zip(self.venv.remotes, chunks, strict=True) if len(chunk)
        ]
        for remote, chunk in jobs:
            remote.send(("env_method", ("evaluate_batch", (chunk,), {})))
        try:
            results = [
                self._receive(worker, remote, len(chunk)) for worker, (remote, chunk) in enumerate(jobs)
            ]
        except (EOFError, ConnectionError) as err:
            raise RuntimeError(
                "a SubprocVecEnv worker died in evaluate_batch (its traceback is above)"
            ) from err
        rewards, info = merge_batches(results)
        return rewards, split_info(info, len(thetas)) if with_infos else []

    def _receive(self, worker: int, remote: Any, rows: int) -> Any:
        """Worker ``worker``'s answer, if it comes within ``rows`` rollout timeouts; else all the workers
        are stopped (the ``SubprocVecEnv`` cannot go on without one) and the error names the env."""
        if not remote.poll(self.timeout * rows):
            for process in self.venv.processes:
                process.terminate()
            self.venv.closed = True
            raise TimeoutError(
                f"{self.env_id}: sub-process worker {worker} did not evaluate its {rows} θ within "
                f"{self.timeout:g} s each (rollout_timeout) and was stopped, with the other workers"
            )
        return remote.recv()


class VecEnvEvaluator(RolloutEvaluator):
    """Step the VecEnv ``num_envs`` rollouts at a time (padding the last chunk, results dropped).

    Infos are always returned: stepping produces them anyway.
    """

    def __init__(self, venv: VecEnv) -> None:
        self.venv = venv

    def evaluate(self, thetas: np.ndarray, with_infos: bool) -> tuple[np.ndarray, Infos]:
        n_envs = self.venv.num_envs
        rewards: list[np.ndarray] = []
        infos: Infos = []
        for start in range(0, len(thetas), n_envs):
            chunk = thetas[start : start + n_envs]
            actions = np.concatenate([chunk, np.repeat(chunk[-1:], n_envs - len(chunk), axis=0)])
            _, reward, dones, info = self.venv.step(actions)
            if not np.all(dones):
                raise RuntimeError(
                    "an episode lasted more than one step: EpisodicTrainer needs envs where one step is one "
                    "whole rollout (see envs.episodic.EpisodicEnv)"
                )
            rewards.append(np.asarray(reward, dtype=np.float64)[: len(chunk)])
            infos.extend(info[: len(chunk)])
        return np.concatenate(rewards), infos


class RayEvaluator(RolloutEvaluator):
    """A project task's batched path split over Ray actors (:class:`trainers.remote.RayBatchEvaluator`)."""

    def __init__(self, remote: RayBatchEvaluator) -> None:
        self.remote = remote

    def evaluate(self, thetas: np.ndarray, with_infos: bool) -> tuple[np.ndarray, Infos]:
        rewards, info = self.remote.evaluate_batch(thetas)
        return rewards, split_info(info, len(thetas)) if with_infos else []


def make_evaluator(
    venv: VecEnv,
    batch_env: gym.Env | None,
    backend: str = "local",
    workers: int = 1,
    seed: int | None = None,
    timeout: float = DEFAULT_ROLLOUT_TIMEOUT,
    env_id: str | None = None,
) -> RolloutEvaluator:
    """The path for this env and backend: its batched path in-process, in the workers (sub-processes,
    the wrapper's vector env or Ray actors, each with the rollout ``timeout``), or plain stepping."""
    wrapper = batch_env.unwrapped if batch_env is not None else None
    if isinstance(wrapper, EpisodicWrapper):
        wrapper.rollout_timeout = timeout  # in this process too (a timer in the main thread)
    if backend == "vector" and isinstance(wrapper, EpisodicWrapper):
        wrapper.vectorization_mode, wrapper.num_workers = "async", workers
    elif backend == "vector" and not workers_have_batch(venv):
        raise ValueError('rollout_backend="vector" needs an env id or an episodic wrapper env')
    if backend == "ray":
        if batch_env is None:
            raise ValueError('rollout_backend="ray" needs an env with a batched path (an id or a gym.Env)')
        if isinstance(wrapper, EpisodicWrapper):
            wrapper.job_runner = RayJobRunner(wrapper, workers, seed, timeout)
            wrapper.attach(wrapper.job_runner)  # the actors end with the env (env.close())
        else:
            spec = batch_env.spec
            if spec is None:
                raise ValueError('rollout_backend="ray" needs an env made by gym.make (its id and kwargs)')
            remote = RayBatchEvaluator(spec, workers, seed, timeout)
            wrapper.attach(remote)
            return RayEvaluator(remote)
    if batch_env is not None:
        return BatchEnvEvaluator(batch_env)
    if workers_have_batch(venv):
        assert isinstance(venv, SubprocVecEnv)
        return SubprocBatchEvaluator(venv, timeout, env_id)
    return VecEnvEvaluator(venv)


def registered_id(env_id: str) -> str:
    """The id Gymnasium registered for ``env_id``: a ``module:id`` form (see :func:`importable_id`) has its
    module imported and is compared as the plain id, so a model trained through a worker's id names the
    same task as one trained in-process."""
    import importlib

    import dreps_gym  # noqa: F401  (registers our ids)

    module, sep, name = env_id.rpartition(":")
    if sep:
        importlib.import_module(module)
    try:
        return gym.spec(name).id
    except gym.error.Error as err:
        raise ValueError(f"env id {env_id!r} is not registered with Gymnasium ({err})") from None
