"""Any step-based Gymnasium env as a parameter-space episodic env (docs/gymnasium.md): one step = episodes.

``gym.make("dreps_gym/Episodic-v0", env_id="Swimmer-v5", policy="linear")`` or
``EpisodicWrapper(gym.make("Pendulum-v1"), policy="rbf")`` gives an env whose action is the parameter
vector θ of a policy (:mod:`envs.policies`), whose ``step(θ)`` runs ``n_episodes`` whole episodes of the
underlying env with that policy and returns their mean undiscounted return, ``terminated=True``. So every
strategy of the project (REPS, DREPS, CMA-ES, ...) and the trainer work on ordinary control tasks.

Seeds. ``reset(seed=s)`` seeds the wrapper's ``np_random`` and starts a fresh run (it also empties the
observation normaliser, so that a seeded reset is reproducible as Gymnasium requires); every batch (one
``step`` or one :meth:`EpisodicWrapper.evaluate_batch`) then draws its episode seeds from it, and each
episode starts with ``inner_env.reset(seed=episode_seed)``. The same seed therefore gives the same
returns, and the episode seeds do not depend on how the batch is executed (in-process, sync or async
vector env).
By default all rows of a batch share the same ``n_episodes`` episode seeds (common random numbers): the
strategies rank the rows of a batch against each other, and with shared start states a difference in
return comes from θ, not from a luckier start, which lowers the variance of the ranking (ARS evaluates
its ± perturbation pairs the same way for the same reason). Successive batches get fresh seeds, so no
policy is tuned to one start state. ``common_random_numbers=False`` gives every row its own seeds.

Observation normalisation (ARS V2, Mania et al. 2018): the ``linear`` policy sees
``(obs − μ) / σ`` with μ, σ the running mean and standard deviation of every state visited so far. The
statistics are frozen during a batch (so all rows see the same policy map and the result is independent
of execution order) and updated afterwards from the batch's states, merged in row order.
:meth:`EpisodicWrapper.get_normalizer_state` / :meth:`EpisodicWrapper.set_normalizer_state` save and
restore them exactly (restore *after* the seeded ``reset``, which empties them); set
:attr:`EpisodicWrapper.update_normalizer` to False to evaluate without changing them.

Batched evaluation: with ``vectorization_mode="sync"`` or ``"async"`` the wrapper builds a Gymnasium vector
env (``gym.make_vec``) of ``num_workers`` copies of the underlying env, each wrapped in a small
:class:`RolloutWorker` that runs whole episodes locally: each round hands every worker a contiguous slice
of rows (``set_attr`` + ``call``, about ``TARGET_ROUNDS`` rounds per batch), so the only traffic is θ in
and the returns out, never one message per env step.

A worker that dies, raises or returns a non-finite value ends the batch with an error naming the θ (row)
it was running; the broken vector env is dropped and the next batch starts a fresh one. With ``"async"``
a worker whose rollout of one θ takes longer than ``rollout_timeout`` seconds (default
:data:`dreps_gym.limits.DEFAULT_ROLLOUT_TIMEOUT`, 600 s) is stopped the same way, the error naming the env
and the θ. In-process rollouts (the main thread of a POSIX process) get the same timeout from a
``SIGALRM`` timer, which stops an env hung in Python code (a sleep, a loop, a socket read); ``"sync"``
rollouts and an env stuck inside C code that never returns to Python cannot be stopped from outside.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dreps_gym.extras import install_line
from dreps_gym.limits import (
    DEFAULT_ROLLOUT_TIMEOUT,
    MAX_BASIS,
    MAX_DIM,
    MAX_EPISODE_STEPS,
    MAX_EPISODES,
    MAX_WORKERS,
)
from dreps_gym.registration import check_env_id
from dreps_gym.validation import check_count
from envs import checks
from envs.episodic import BatchInfo, EpisodicEnv
from envs.normalizer import RunningNormalizer, observation_statistics
from envs.policies import Policy, default_horizon, make_policy
from envs.progress import ProgressBoard, ProgressSlot

VECTORIZATION_MODES = (None, "sync", "async")
_SEED_HIGH = 2**31 - 1
MUJOCO_HINT = f"the MuJoCo tasks need the mujoco extra: {install_line('mujoco')}"


# ---------------------------------------------------------------------------------------------- episodes
@dataclass(frozen=True)
class RolloutResult:
    """Mean return of one θ over its episodes, env steps used, and the visited states' statistics."""

    mean_return: float
    env_steps: int
    obs_count: float
    obs_mean: np.ndarray
    obs_m2: np.ndarray  # in units of obs_unit² (:mod:`envs.normalizer`)
    obs_unit: np.ndarray
    returns: tuple[float, ...] = ()  # each episode's return, in the order of its seeds


def run_episodes(
    env: gym.Env,
    act: Callable[[np.ndarray, int], np.ndarray],
    seeds: Sequence[int],
    max_steps: int,
) -> RolloutResult:
    """Run one episode per seed with ``act(obs, t)``; undiscounted returns, at most ``max_steps`` each.

    This is the only episode loop of the project: the in-process path, the vector-env workers and the
    hand-off to other controllers (the ARS baseline's deterministic policy) all use it.
    """
    returns, steps, visited = [], 0, []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        total, t, done = 0.0, 0, False
        states = [np.asarray(obs, dtype=np.float64)]
        while not done and t < max_steps:
            obs, reward, terminated, truncated, _ = env.step(act(states[-1], t))
            total += float(reward)
            t += 1
            done = terminated or truncated
            states.append(np.asarray(obs, dtype=np.float64))
        episode = np.stack(states)
        if not np.all(np.isfinite(episode)):  # checked first: a NaN observation makes a NaN action
            raise RuntimeError(f"the episode with seed {seed} returned a non-finite observation")
        if not np.isfinite(total):
            raise RuntimeError(f"the episode with seed {seed} returned a non-finite return {total}")
        returns.append(total)
        steps += t
        visited.append(episode)
    count, mean, m2, unit = observation_statistics(np.concatenate(visited))
    return RolloutResult(float(np.mean(returns)), steps, count, mean, m2, unit, tuple(returns))


def policy_controller(
    policy: Policy, theta: np.ndarray, scale: tuple[np.ndarray, np.ndarray]
) -> Callable[[np.ndarray, int], np.ndarray]:
    """``act(obs, t)`` of ``policy`` at ``θ``, normalising observations with ``scale = (μ, σ)``."""
    state = policy.start(theta)
    mu, sigma = scale
    if policy.uses_observations:
        return lambda obs, t: policy.act(state, (obs - mu) / sigma, t)
    return lambda obs, t: policy.act(state, obs, t)


Job = tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]  # θ, episode seeds, (μ, σ)
#: A batch is cut into about this many rounds (the progress bar's ticks). Every round waits for its
#: slowest worker, so one round, where each worker's share averages over many episodes, balances
#: uneven episode lengths best: on Hopper-v5 with 2 workers, 1.5-1.6x the in-process rate against
#: 1.27x with 5 rounds (``benchmarks/bench_rollouts.py``).
TARGET_ROUNDS = 1


class RolloutWorker(gym.Wrapper):
    """Runs whole episodes inside a vector env's sub-process: set ``policy`` once, ``jobs`` per round."""

    policy: Policy | None = None
    max_steps: int = 0
    jobs: tuple[Job, ...] = ()
    #: Where this worker records the job it runs (the vector env's workers; None on Ray actors).
    progress: ProgressSlot | None = None

    def run_jobs(self) -> list[RolloutResult]:
        assert self.policy is not None or not self.jobs
        jobs, self.jobs = self.jobs, ()
        out = []
        for index, (theta, seeds, scale) in enumerate(jobs):
            if self.progress is not None:
                self.progress.start(index)
            out.append(
                run_episodes(self.env, policy_controller(self.policy, theta, scale), seeds, self.max_steps)
            )
        return out


# ---------------------------------------------------------------------------------------------- the env
class EpisodicWrapper(EpisodicEnv):
    """A step-based env with a Box action space and a 1-D Box observation as a θ -> return env.

    :param env: the underlying env (an instance, or an id for ``gym.make``).
    :param policy: ``"linear"``, ``"rbf"`` (RBF in time), ``"dmp"`` or a callable ``fn(θ, obs) -> action``
        (then give ``n_params``); see :mod:`envs.policies` for the parameter counts.
    :param env_kwargs: keyword arguments for ``gym.make`` when ``env`` is an id.
    :param n_episodes: episodes per θ; the reward is their mean return.
    :param param_bound: θ lives in the Box ``[-param_bound, param_bound]^D`` (SB3 needs finite bounds).
    :param n_basis: basis functions per action dimension of the time-based policies.
    :param max_episode_steps: cap per episode; defaults to the env's time limit (one of them must exist).
    :param common_random_numbers: all rows of a batch share their episode seeds (see the module doc).
    :param normalize_observations: the ``linear`` policy normalises observations (ARS V2); False = raw.
    :param vectorization_mode: None (in-process), ``"sync"`` or ``"async"`` (``gym.make_vec``).
    :param num_workers: sub-envs of the vector env (at most :data:`dreps_gym.limits.MAX_WORKERS`, 128).
    :param progress_bar: show a tqdm bar over each batch's rollouts.
    :param rollout_timeout: seconds one θ's rollout may take (default 600 s): an ``"async"`` worker past
        it is stopped, an in-process one interrupted, and the batch fails naming the env and the θ.

    ## Version History

    * v0 (``dreps_gym/Episodic-v0`` and the ``dreps_gym/*-linear-v0`` ids): linear (ARS V2), RBF, DMP
      and callable policies, common random numbers, vector-env batches (dreps-gym 0.1.0); Ray actors, a
      dead worker named (0.2.0); rollout timeouts, bounded workers and D, and per-episode returns for
      the evaluation protocol (unreleased). The episode seeds and returns of a seed are unchanged.
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 1}

    def __init__(
        self,
        env: gym.Env | str,
        policy: str | Callable[[np.ndarray, np.ndarray], Any] = "linear",
        *,
        env_kwargs: dict[str, Any] | None = None,
        n_episodes: int = 1,
        param_bound: float = 10.0,
        n_basis: int = 10,
        n_params: int | None = None,
        max_episode_steps: int | None = None,
        common_random_numbers: bool = True,
        normalize_observations: bool = True,
        vectorization_mode: str | None = None,
        num_workers: int = 2,
        progress_bar: bool = False,
        render_mode: str | None = None,
        rollout_timeout: float = DEFAULT_ROLLOUT_TIMEOUT,
    ) -> None:
        super().__init__(render_mode=render_mode)
        _check_options(n_episodes, param_bound, vectorization_mode, num_workers)
        self.rollout_timeout = check_timeout(rollout_timeout)
        _check_sizes(n_basis, n_params)
        self.env_kwargs = dict(env_kwargs or {})
        self.inner = _make_inner(env, self.env_kwargs)
        self.inner_spec = self.inner.spec
        _check_spaces(self.inner)
        self.max_steps = _max_steps(self.inner, max_episode_steps)
        obs_dim = int(self.inner.observation_space.shape[0])
        act_space = self.inner.action_space
        horizon = self.max_steps if policy in ("rbf", "dmp") else 2
        self.policy = make_policy(policy, obs_dim, act_space.low, act_space.high, horizon, n_basis, n_params)
        _check_dimension(self.policy, obs_dim)
        self.action_space = spaces.Box(
            -param_bound, param_bound, shape=(self.policy.n_params,), dtype=np.float64
        )
        self.n_episodes = int(n_episodes)
        self.common_random_numbers = bool(common_random_numbers)
        self.normalize_observations = bool(normalize_observations) and self.policy.uses_observations
        self.normalizer = RunningNormalizer(obs_dim)
        #: Update the normaliser from each batch's states (False: evaluate without changing it).
        self.update_normalizer = self.normalize_observations
        self.vectorization_mode, self.num_workers = vectorization_mode, int(num_workers)
        self.progress_bar = bool(progress_bar)
        self._vector_env: gym.vector.VectorEnv | None = None
        self._board: ProgressBoard | None = None
        #: Runs a batch's jobs elsewhere (e.g. on Ray actors) instead of the two paths here; the seeds,
        #: the frozen scale and the merge in row order stay in this env, so the numbers do not change.
        self.job_runner: Callable[[list[Job]], list[RolloutResult]] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A seeded reset starts a new run: fresh ``np_random`` and an empty normaliser."""
        if seed is not None:
            self.normalizer = RunningNormalizer(self.normalizer.mean.size)
        return super().reset(seed=seed, options=options)

    # ------------------------------------------------------------------ normaliser persistence
    def get_normalizer_state(self) -> dict[str, np.ndarray]:
        """Arrays ``count`` (0-d), ``mean``, ``m2`` of the running observation statistics (copy)."""
        return self.normalizer.get_state()

    def set_normalizer_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_normalizer_state` returned (exactly: no re-computation)."""
        self.normalizer.set_state(state)

    def observation_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """``(μ, σ)`` the policy divides observations by now (identity when normalisation is off)."""
        if not self.normalize_observations:
            dim = self.normalizer.mean.shape
            return np.zeros(dim), np.ones(dim)
        return self.normalizer.scale()

    # ------------------------------------------------------------------ evaluation
    def episode_seeds(self, n_rows: int) -> np.ndarray:
        """``(n_rows, n_episodes)`` episode seeds of the next batch, drawn from ``np_random``."""
        if self.common_random_numbers:
            shared = self.np_random.integers(0, _SEED_HIGH, size=self.n_episodes)
            return np.broadcast_to(shared, (n_rows, self.n_episodes))
        return self.np_random.integers(0, _SEED_HIGH, size=(n_rows, self.n_episodes))

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        seeds = self.episode_seeds(len(thetas))
        scale = self.observation_scale()
        jobs = [(theta, row, scale) for theta, row in zip(thetas, seeds, strict=True)]
        results = self._run_jobs(jobs)
        if self.update_normalizer:
            for result in results:
                self.normalizer.merge(result.obs_count, result.obs_mean, result.obs_m2, result.obs_unit)
        rewards = np.array([r.mean_return for r in results])
        return rewards, {"env_steps": np.array([r.env_steps for r in results], dtype=np.int64)}

    def evaluate_controller(self, act: Callable[[np.ndarray, int], np.ndarray]) -> tuple[float, int]:
        """Mean return and env steps of any controller ``act(obs, t)`` on the next batch's episode seeds.

        Baselines whose policy is not a θ of this env (the ARS agent) are scored on the same episodes
        this way; the normaliser is not touched.
        """
        result = run_episodes(self.inner, act, self.episode_seeds(1)[0], self.max_steps)
        return result.mean_return, result.env_steps

    def episode_returns(self, theta: np.ndarray, seeds: Sequence[int]) -> tuple[np.ndarray, int]:
        """Each episode's return of the policy at ``θ`` on the given episode seeds, and the env steps.

        This is how a policy is scored (:mod:`envs.evaluation`): the episodes run where the batches run
        (in-process, the vector env's workers or Ray actors), one job per episode, with the observation
        scale frozen as it is now. Neither ``np_random`` nor the normaliser moves, so training after an
        evaluation is exactly what it would have been without it.
        """
        theta = self.check_actions(theta)
        if len(theta) != 1:
            raise ValueError(f"theta must be one parameter vector, got {len(theta)}")
        theta = np.clip(theta[0], self.action_space.low, self.action_space.high)
        scale = self.observation_scale()
        results = self._run_jobs([(theta, np.asarray([seed], dtype=np.int64), scale) for seed in seeds])
        returns = np.array([value for result in results for value in result.returns], dtype=np.float64)
        return returns, int(sum(result.env_steps for result in results))

    def _run_jobs(self, jobs: list[Job]) -> list[RolloutResult]:
        if self.job_runner is not None:
            return self.job_runner(jobs)
        return self._run_vectorized(jobs) if self.vectorization_mode else self._run_here(jobs)

    def _run_here(self, jobs: list[Job]) -> list[RolloutResult]:
        out = []
        for row, (theta, seeds, scale) in enumerate(self._progress(jobs, len(jobs))):
            with self._deadline(row):
                act = policy_controller(self.policy, theta, scale)
                out.append(run_episodes(self.inner, act, seeds, self.max_steps))
        return out

    @contextlib.contextmanager
    def _deadline(self, row: int) -> Iterator[None]:
        """In this process, θ #``row`` may run ``rollout_timeout`` seconds: a ``SIGALRM`` timer (the main
        thread of a POSIX process) raises ``TimeoutError`` in the env's Python code past it. An env stuck
        inside C code that never returns to Python cannot be stopped this way: run it on a worker
        backend. The timer and the previous ``SIGALRM`` handler are restored after each θ."""
        if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
            yield
            return

        def expired(signum: int, frame: Any) -> None:
            raise TimeoutError(
                f"{self._env_name()}: θ #{row} ran for more than {self.rollout_timeout:g} s "
                "(rollout_timeout) in this process and was stopped"
            )

        previous = signal.signal(signal.SIGALRM, expired)
        signal.setitimer(signal.ITIMER_REAL, self.rollout_timeout)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)

    def _run_vectorized(self, jobs: list[Job]) -> list[RolloutResult]:
        """Rounds of ``per_worker`` contiguous rows for each sub-env; results come back in row order."""
        vec = self._vector()
        k = vec.num_envs
        per_worker = max(1, -(-len(jobs) // (k * TARGET_ROUNDS)))
        size = k * per_worker
        rounds = [jobs[start : start + size] for start in range(0, len(jobs), size)]
        out: list[RolloutResult] = []
        for chunk in self._progress(rounds, len(rounds)):
            try:
                vec.set_attr("jobs", [tuple(chunk[i * per_worker : (i + 1) * per_worker]) for i in range(k)])
                for results in self._call_jobs(vec, len(out), per_worker):
                    out.extend(results)
            except (EOFError, BrokenPipeError, ConnectionResetError) as err:
                raise self._worker_died(len(out), per_worker) from err
            except BaseException:
                self._drop_vector()  # an env that raised closed its worker's pipe: none of it is reusable
                raise
        return out

    def _call_jobs(self, vec: gym.vector.VectorEnv, first_row: int, per_worker: int) -> Any:
        """``vec.call("run_jobs")``; on the async vector env, no θ may run longer than the timeout."""
        pipes = getattr(vec, "parent_pipes", None)
        if self._board is None or pipes is None:
            return vec.call("run_jobs")
        from multiprocessing.connection import wait

        self._board.clear()
        vec.call_async("run_jobs")
        waiting = set(range(vec.num_envs))
        while waiting:
            left = {i: self.rollout_timeout - self._board.running_for(i) for i in waiting}
            late = [i for i, seconds in left.items() if seconds <= 0]
            if late:
                raise self._worker_hung(late[0], first_row + late[0] * per_worker + self._board.job(late[0]))
            ready = wait([pipes[i] for i in waiting], timeout=min(left.values()))
            waiting = {i for i in waiting if pipes[i] not in ready}
        return vec.call_wait()

    def _worker_hung(self, worker: int, row: int) -> TimeoutError:
        """The error for a worker past ``rollout_timeout``: the env, the worker and the θ; all workers are
        stopped (the next batch starts a fresh vector env)."""
        self._drop_vector()
        return TimeoutError(
            f"{self._env_name()}: rollout worker {worker} ran θ #{row} for more than "
            f"{self.rollout_timeout:g} s (rollout_timeout) and was stopped"
        )

    def _worker_died(self, first_row: int, per_worker: int) -> RuntimeError:
        """The error for a vector-env worker that died mid-round (an ``os._exit`` or a crash in the env):
        which worker, its exit code and the θ (row of the batch) it was running. The broken vector
        env is dropped; the next batch starts a fresh one."""
        processes = list(getattr(self._vector_env, "processes", []))
        deadline = time.monotonic() + 5.0
        while not any(p.exitcode is not None for p in processes) and time.monotonic() < deadline:
            time.sleep(0.01)  # the pipe closes as the worker exits; its exit code follows at once
        dead = next((i for i, p in enumerate(processes) if p.exitcode is not None), None)
        code = processes[dead].exitcode if dead is not None else None
        job = self._board.job(dead) if dead is not None and self._board is not None else 0
        self._drop_vector()
        if dead is None:
            return RuntimeError("a rollout worker stopped answering while evaluating this batch")
        row = first_row + dead * per_worker + job
        return RuntimeError(
            f"{self._env_name()}: rollout worker {dead} died (exit code {code}) while evaluating θ #{row}"
        )

    def _env_name(self) -> str:
        return self.inner_spec.id if self.inner_spec is not None else type(self.inner.unwrapped).__name__

    def _drop_vector(self) -> None:
        """End the vector env's workers at once and forget it (its ``close()`` would wait for the answer
        of a dead or hung worker); the next batch makes a fresh one."""
        vec, self._vector_env = self._vector_env, None
        for process in getattr(vec, "processes", []):
            if process.is_alive():
                process.terminate()
            process.join(timeout=5)
            if process.is_alive():  # an env that ignores SIGTERM
                process.kill()
                process.join(timeout=5)
        for pipe in getattr(vec, "parent_pipes", []):
            if pipe is not None:
                pipe.close()
        if vec is not None:
            vec.closed = True
        if self._board is not None:
            self._board.close()
            self._board = None

    def _vector(self) -> gym.vector.VectorEnv:
        if self._vector_env is None:
            if self.inner_spec is None:
                raise ValueError("vectorization_mode needs an env made by gym.make (its spec is copied)")
            spec_kwargs = {**self.inner_spec.kwargs, **self.env_kwargs}
            self._vector_env = gym.make_vec(
                self.inner_spec.id,
                num_envs=self.num_workers,
                vectorization_mode=self.vectorization_mode,
                wrappers=[RolloutWorker],
                **spec_kwargs,
            )
            self._vector_env.set_attr("policy", [self.policy] * self.num_workers)
            self._vector_env.set_attr("max_steps", [self.max_steps] * self.num_workers)
            if self.vectorization_mode == "async":
                self._board = ProgressBoard(self.num_workers)
                self._vector_env.set_attr("progress", [self._board.slot(i) for i in range(self.num_workers)])
        return self._vector_env

    def _progress(self, items: list[Any], total: int) -> Any:
        if not self.progress_bar:
            return items
        from tqdm.auto import tqdm

        return tqdm(
            items, total=total, desc="rollouts", unit="round" if self.vectorization_mode else "rollout"
        )

    def close(self) -> None:
        if self._vector_env is not None:
            self._vector_env.close()
            self._vector_env = None
        if self._board is not None:
            self._board.close()
            self._board = None
        self.inner.close()
        super().close()


def make_episodic(env_id: str, **kwargs: Any) -> EpisodicWrapper:
    """Entry point of ``dreps_gym/Episodic-v0``: ``gym.make("dreps_gym/Episodic-v0", env_id=..., ...)``."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a Gymnasium id string, got {type(env_id).__name__}")
    return EpisodicWrapper(env_id, **kwargs)


# ---------------------------------------------------------------------------------------------- checks
def _make_inner(env: gym.Env | str, env_kwargs: dict[str, Any]) -> gym.Env:
    if isinstance(env, gym.Env):
        if env_kwargs:
            raise ValueError("env_kwargs only apply when env is an id string")
        return env
    if not isinstance(env, str):
        raise TypeError(f"env must be a gymnasium.Env or an id string, got {type(env).__name__}")
    try:
        return gym.make(check_env_id(env, "env_id"), **env_kwargs)
    except gym.error.DependencyNotInstalled as err:
        raise gym.error.DependencyNotInstalled(f"{err}; {dependency_hint(env)}") from err


def dependency_hint(env_id: str) -> str:
    """How to install what the Gymnasium task ``env_id`` needs: its family's extra, named by its entry
    point (``gymnasium.envs.mujoco...`` is the project's ``mujoco`` extra, ``...box2d...`` its ``box2d``)."""
    entry = str(gym.spec(env_id).entry_point)
    family = entry.split(":")[0].split(".")[2] if entry.startswith("gymnasium.envs.") else None
    if family == "mujoco":
        return MUJOCO_HINT
    if family == "box2d":
        return f"the Box2D tasks need the box2d extra: {install_line('Box2D')}"
    if family is not None:
        return f'the {family} tasks need Gymnasium\'s {family} extra: pip install "gymnasium[{family}]"'
    return f"{env_id} needs a package that is not installed (its entry point: {entry})"


def _check_spaces(env: gym.Env) -> None:
    if not isinstance(env.action_space, spaces.Box):
        raise ValueError(
            f"env action_space must be a gymnasium.spaces.Box (continuous actions), got {env.action_space}"
        )
    obs_space = env.observation_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"env observation_space must be a 1-D Box (a flat vector), got {obs_space}")


def _max_steps(env: gym.Env, max_episode_steps: int | None) -> int:
    if max_episode_steps is not None:
        return check_count(max_episode_steps, "max_episode_steps", 1, MAX_EPISODE_STEPS)
    spec_limit = env.spec.max_episode_steps if env.spec is not None else None
    if spec_limit is None:
        raise ValueError("env has no time limit: pass max_episode_steps so that no episode can run forever")
    return default_horizon(check_count(spec_limit, "the env's max_episode_steps", 2, MAX_EPISODE_STEPS))


def _check_options(n_episodes: int, param_bound: float, mode: str | None, num_workers: int) -> None:
    check_count(n_episodes, "n_episodes", 1, MAX_EPISODES)
    if (
        isinstance(param_bound, bool)
        or not isinstance(param_bound, (int, float))
        or not 0 < param_bound < 1e300
    ):
        raise ValueError(f"param_bound must be a finite positive number, got {param_bound!r}")
    if mode not in VECTORIZATION_MODES:
        raise ValueError(f"vectorization_mode must be one of {VECTORIZATION_MODES}, got {mode!r}")
    check_count(num_workers, "num_workers", 1, MAX_WORKERS)


def check_timeout(seconds: float) -> float:
    """A rollout timeout: a positive, finite number of seconds."""
    return checks.real("rollout_timeout", seconds, 0.0, strict_low=True)


def _check_dimension(policy: Policy, obs_dim: int) -> None:
    """D within :data:`dreps_gym.limits.MAX_DIM` before anything of size D² exists (the trainer's
    covariance): 100,000 observations give a linear policy D = 100,001, a 74.5 GiB covariance."""
    if policy.n_params > MAX_DIM:
        raise ValueError(
            f"the policy has D = {policy.n_params:,} parameters (observation length {obs_dim:,}, action "
            f"length {policy.act_dim:,}); at most {MAX_DIM:,} are supported"
        )


def _check_sizes(n_basis: int, n_params: int | None) -> None:
    """The policy's sizes, bounded before its feature matrix is allocated (:mod:`dreps_gym.limits`)."""
    check_count(n_basis, "n_basis", 2, MAX_BASIS)
    if n_params is not None:
        check_count(n_params, "n_params", 1, MAX_DIM)
