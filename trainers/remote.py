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
same chunk is a ``RuntimeError`` naming the env, the chunk and its θ (rows of the batch). A chunk of m θ
that has not come back after m × ``timeout`` seconds (the trainer's ``rollout_timeout``, default 600 s
per θ) is a hung actor: it is killed, replaced and the chunk run again once, and a second time out is a
``TimeoutError`` naming the env and the θ. An exception raised by the env itself is re-raised as it is:
running it again would fail again.

The actors make their env from the driver's own ``EnvSpec`` (Ray pickles it, entry point included), so an
id registered only in the driver, e.g. by a script, works in them too; an entry point the actors cannot
load is one ``RuntimeError`` naming the env. A Ray that :class:`RayActors` started itself (no cluster
was connected) is shut down when the last of its users closes, so no Ray process outlives the run, a
Ctrl-C included (the trainer's env closes on the way out).

This module imports only gymnasium, numpy and :mod:`envs`, so the actors start without torch.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

import dreps_gym  # noqa: F401  (registers the ids, also in a fresh actor)
from dreps_gym.limits import DEFAULT_ROLLOUT_TIMEOUT
from envs.policies import Policy
from envs.wrappers import Job, RolloutResult, RolloutWorker

RAY_HINT = 'rollout_backend="ray" needs Ray: pip install "dreps-gym[ray]"'
#: Chunks per actor and batch: more chunks balance uneven episode lengths, fewer save round trips.
CHUNKS_PER_ACTOR = 4
#: Seconds an actor may take to start and make its env; longer means the cluster has no CPU for it.
START_TIMEOUT = 120.0


class _EnvActor:
    """The body of one Ray actor: an env made from its id, running episodes or batches on request."""

    def __init__(self, env: str | EnvSpec, env_kwargs: Mapping[str, Any], seed: int | None) -> None:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        self.env = gym.make(env, **dict(env_kwargs))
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


#: The Ray this module started itself (empty: none): ``users`` (the last to close shuts it down),
#: ``head``, the processes ``ray.init`` started, and ``tree``, every process of theirs seen so far (the
#: raylet's agents, the actors), for :func:`kill_own_ray`.
_OWN_RAY: dict[str, Any] = {}


def _join_or_start_ray(ray: Any, n_workers: int) -> bool:
    """Connect to the cluster (already connected, ``RAY_ADDRESS``) or start a local Ray; True if this
    module started it, i.e. must shut it down."""
    if not ray.is_initialized():
        import psutil  # Ray's own copy, importable once ray is

        address = os.environ.get("RAY_ADDRESS")
        before = {child.pid for child in psutil.Process().children()}
        ray.init(
            address=address, num_cpus=None if address else n_workers, include_dashboard=False,
            log_to_driver=False,
        )  # fmt: skip
        if address is None:
            head = [child for child in psutil.Process().children() if child.pid not in before]
            _OWN_RAY.update(users=0, head=head, tree={})
            _remember_ray_processes()
    if "users" not in _OWN_RAY:
        return False
    _OWN_RAY["users"] += 1
    return True


def _release_ray(ray: Any) -> None:
    """One user of the Ray this module started is done; the last one shuts it down."""
    _OWN_RAY["users"] -= 1
    if _OWN_RAY["users"] <= 0:
        ray.shutdown()
        _OWN_RAY.clear()  # after: a second Ctrl-C during the shutdown still finds every process


def _remember_ray_processes() -> None:
    """Add the head processes' descendants alive now to ``tree`` (psutil ignores a reused pid later)."""
    for process in _OWN_RAY.get("head", []):
        with contextlib.suppress(Exception):  # gone already (psutil.NoSuchProcess)
            for member in [process, *process.children(recursive=True)]:
                _OWN_RAY["tree"][member.pid] = member


def kill_own_ray() -> None:
    """Kill at once every process of the Ray this module started: its head processes and theirs (the
    raylet's agents and actors). For an exit that cannot wait for ``ray.shutdown()`` (a second Ctrl-C):
    the raylet dies with this process, but its two agents outlived it for good."""
    if not _OWN_RAY:
        return
    _remember_ray_processes()
    for member in _OWN_RAY["tree"].values():
        with contextlib.suppress(Exception):  # gone in the meantime
            member.kill()
    _OWN_RAY.clear()


class RayActors:
    """``K`` actors owning one env each; :meth:`map` runs a method over chunks, in order, with retries.

    ``env`` is an id or the driver's ``EnvSpec`` (see the module doc); ``timeout`` is seconds per row of
    a chunk (per θ).
    """

    def __init__(
        self,
        n_workers: int,
        env: str | EnvSpec,
        env_kwargs: Mapping[str, Any],
        seed: int | None,
        setup: Callable[[Any], Any] | None = None,
        timeout: float = DEFAULT_ROLLOUT_TIMEOUT,
    ) -> None:
        self.ray = ray_module()
        self._owns_ray = _join_or_start_ray(self.ray, n_workers)
        self.env_id = env if isinstance(env, str) else env.id
        self.timeout = timeout
        self._actor_class = self.ray.remote(num_cpus=1, max_restarts=0)(_EnvActor)
        self._args = (env, dict(env_kwargs), seed)
        self._setup = setup
        self.actors: list[Any] = []
        try:
            cpus = self.ray.cluster_resources().get("CPU", 0)
            if cpus < n_workers:
                raise ValueError(f"rollout_workers={n_workers} but the Ray cluster has {cpus:g} CPUs")
            self.actors = [self._start() for _ in range(n_workers)]
        except BaseException:
            self.close()
            raise

    def _start(self) -> Any:
        """A new actor, ready (its env made): a clear error instead of waiting forever for a CPU, or
        instead of a bare ``ActorDiedError`` when the actor cannot make the env."""
        from ray.exceptions import GetTimeoutError, RayActorError, RayTaskError

        actor = self._actor_class.remote(*self._args)
        ready = self._setup(actor) if self._setup is not None else actor.pid.remote()
        try:
            self.ray.get(ready, timeout=START_TIMEOUT)
            _remember_ray_processes()
        except (RayActorError, RayTaskError) as err:
            self.ray.kill(actor)
            raise RuntimeError(
                f"a Ray rollout actor could not make {self.env_id}: {_last_line(err)}. An id registered "
                "in this process reaches the actors with its entry point, which they must be able to "
                "import (a module on their PYTHONPATH, or a class defined in the script itself)"
            ) from None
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
        running: dict[Any, tuple[int, int, float]] = {}  # ref -> (chunk, actor slot, deadline)
        free = list(range(len(self.actors)))

        def again(err: BaseException, index: int, slot: int) -> None:
            """A dead or hung actor: a new one, and its chunk once more (not a third time)."""
            if index in retried:
                raise _gave_up(err, self.env_id, chunks, index) from err
            retried.add(index)
            pending.append(index)
            self.actors[slot] = self._start()

        while pending or running:
            while pending and free:
                index, slot = pending.pop(), free.pop()
                ref = getattr(self.actors[slot], method).remote(chunks[index])
                running[ref] = (index, slot, time.monotonic() + self.timeout * max(1, len(chunks[index])))
            wait = max(0.0, min(deadline for _, _, deadline in running.values()) - time.monotonic())
            ready, _ = self.ray.wait(list(running), num_returns=1, timeout=wait)
            for ref in ready:
                index, slot, _ = running.pop(ref)
                try:
                    results[index] = self.ray.get(ref)
                except RayTaskError as err:  # the env raised: not a death, do not run it again
                    cause = err.cause if isinstance(err.cause, BaseException) else None
                    raise (cause or RuntimeError(str(err))) from err
                except RayActorError as err:
                    again(err, index, slot)
                free.append(slot)
            for ref in [] if ready else self._late(running):
                index, slot, _ = running.pop(ref)
                self.ray.kill(self.actors[slot])  # hung: end it, then as for a death
                again(self._hung(chunks, index), index, slot)
                free.append(slot)
        return results

    def _hung(self, chunks: Sequence[Any], index: int) -> TimeoutError:
        return TimeoutError(
            f"{self.env_id}: a Ray rollout worker ran θ {_rows(chunks, index)} (chunk {index} of "
            f"{len(chunks)}) for more than {self.timeout:g} s per θ (rollout_timeout)"
        )

    @staticmethod
    def _late(running: Mapping[Any, tuple[int, int, float]]) -> list[Any]:
        now = time.monotonic()
        return [ref for ref, (_, _, deadline) in running.items() if deadline <= now]

    def close(self) -> None:
        """Kill the actors; the last user of a Ray this module started shuts it down."""
        for actor in self.actors:
            self.ray.kill(actor)
        self.actors = []
        if self._owns_ray:
            self._owns_ray = False
            _release_ray(self.ray)


def _rows(chunks: Sequence[Any], index: int) -> str:
    """``#first–#last``: the rows of the batch that chunk ``index`` holds (chunks are contiguous)."""
    first = sum(len(chunk) for chunk in chunks[:index])
    last = first + len(chunks[index]) - 1
    return f"#{first}" if last == first else f"#{first}–#{last}"


def _gave_up(err: BaseException, env_id: str, chunks: Sequence[Any], index: int) -> Exception:
    """The error for a chunk whose actor died or hung twice: no third try."""
    rows = _rows(chunks, index)
    if isinstance(err, TimeoutError):
        return TimeoutError(f"{err}, twice (its actor was replaced once); giving up")
    return RuntimeError(
        f"{env_id}: a Ray rollout worker died twice running chunk {index} of {len(chunks)} (θ {rows} of "
        f"the batch); giving up: {_last_line(err)}"
    )


def _last_line(err: BaseException) -> str:
    """The gist of a Ray error, whose text is often a whole remote traceback."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return lines[-1] if lines else type(err).__name__


def chunked(items: Sequence[Any], n_workers: int) -> list[Sequence[Any]]:
    """Contiguous chunks, about :data:`CHUNKS_PER_ACTOR` per worker."""
    size = max(1, math.ceil(len(items) / (n_workers * CHUNKS_PER_ACTOR)))
    return [items[start : start + size] for start in range(0, len(items), size)]


class RayJobRunner:
    """The episodic wrapper's job runner (``EpisodicWrapper.job_runner``): episodes on Ray actors."""

    def __init__(
        self, wrapper: Any, n_workers: int, seed: int | None, timeout: float = DEFAULT_ROLLOUT_TIMEOUT
    ) -> None:
        spec = wrapper.inner_spec
        if spec is None:
            raise ValueError('rollout_backend="ray" needs an underlying env made by gym.make (its spec)')
        policy, max_steps = wrapper.policy, wrapper.max_steps
        self.n_workers = n_workers
        self.actors = RayActors(
            n_workers, spec, wrapper.env_kwargs, seed,
            setup=lambda actor: actor.set_policy.remote(policy, max_steps), timeout=timeout,
        )  # fmt: skip

    def __call__(self, jobs: list[Job]) -> list[RolloutResult]:
        if not jobs:
            return []
        return [r for chunk in self.actors.map("run_jobs", chunked(jobs, self.n_workers)) for r in chunk]

    def close(self) -> None:
        self.actors.close()


class RayBatchEvaluator:
    """The batched path of a project task, split over Ray actors (deterministic tasks: same numbers)."""

    def __init__(
        self, spec: EnvSpec, n_workers: int, seed: int | None, timeout: float = DEFAULT_ROLLOUT_TIMEOUT
    ) -> None:
        self.n_workers = n_workers
        self.actors = RayActors(n_workers, spec, {}, seed, timeout=timeout)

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
