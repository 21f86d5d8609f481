"""The SB3-style trainer: rollouts, callbacks, logging and persistence around an ask/tell strategy.

A strategy (REPS, nDREPS, DREPS, CMA-ES, your own) only proposes parameter vectors and learns from their
rewards. :class:`EpisodicTrainer` owns everything else and mimics ``stable_baselines3``'s ``BaseAlgorithm``
closely enough that SB3's own callbacks (``EvalCallback``, ``StopTrainingOnRewardThreshold``,
``CheckpointCallback``, ``CallbackList``, ``ProgressBarCallback``) and ``evaluate_policy`` work unchanged:

* one timestep is one rollout (one episode of a parameter-space episodic env);
* ``callback.on_step()`` runs once per rollout, ``on_rollout_end()`` once per policy update;
* ``get_env()`` returns a ``VecEnv``, ``logger`` is SB3's ``Logger``, ``predict`` has SB3's signature.

One update: ``ask(rollouts_per_update)`` (the strategy's ``batch_size`` if it has one, as CMA-ES does,
else ``n_rollouts``); evaluate the batch (the fastest path the env offers, see :mod:`trainers.rollouts`); then
``on_step()`` per rollout (``self.locals``: ``theta``, ``reward``, ``rollout_index``, ``thetas``,
``rewards``, ``dones``, ``infos``); ``tell``; logging; ``on_rollout_end()`` (``self.locals`` adds
``info``, the strategy's info dict, and ``policy_mean_reward``, the reward of the mean of the policy that
drew the batch, evaluated along with it). A callback that
returns False from ``on_step`` stops training at once, and the unfinished batch is not told.

Writing your own strategy
-------------------------
Anything with this interface can be passed as ``strategy=`` (an instance, or a class built as
``cls(mean, cov, seed=seed, **strategy_params)``):

* ``ask(n) -> (n, D) array`` — the parameter vectors to evaluate next;
* ``tell(thetas, rewards) -> dict`` — learn from them (rewards are maximised); the returned dict's keys
  ``kl, eta, nu, omega, n_low, n_high, guard, ess, entropy`` are logged when present, and ``stopped``
  (true once it has stopped itself) as ``train/stopped`` (:data:`trainers.strategies.base.INFO_KEYS`
  lists what the built-in strategies return);
* ``mean`` and ``cov`` — the current Gaussian search distribution (``predict`` uses them);
* optional: ``get_state() -> (json_dict, arrays_dict)`` / ``set_state(json_dict, arrays_dict)`` so that
  ``save``/``load`` resume it exactly, ``name`` for TensorBoard run names, and ``batch_size`` (the number
  of samples it wants per ``ask``) when it, not the trainer, fixes the batch.

Beside this module: the argument checks and the strategy's construction (:mod:`trainers.arguments`), the
evaluation paths (:mod:`trainers.rollouts`), the saved state, ``model.state`` (:mod:`trainers.state`),
saving, loading and SB3's parameter API (:mod:`trainers.persistence`) and the model-file format (a zip of
JSON and ``.npz`` data, never a pickle: :mod:`trainers.save_util`). This module holds the training loop,
logging and prediction.

Subclassing :class:`trainers.strategies.Strategy` gives ``ask``, ``policy`` and the persistence for free.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common import utils as sb3_utils
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv

import dreps_gym
from dreps_gym.limits import DEFAULT_ROLLOUT_TIMEOUT, MAX_COUNT, MAX_ENVS, MAX_POPULATION
from dreps_gym.validation import check_count
from envs.wrappers import check_timeout
from trainers.arguments import (
    build_strategy,
    check_init_mean,
    check_init_std,
    integral,
    reject_sb3_policy_form,
    reject_strategy_kwarg,
)
from trainers.persistence import TrainerPersistence
from trainers.rollouts import (
    GymLike,
    RolloutEvaluator,
    check_rollout_backend,
    env_id_of,
    make_evaluator,
    wrap_env,
)
from trainers.save_util import FORMAT_NAME, FORMAT_VERSION, read_model_file
from trainers.state import InState, TrainerState

__all__ = [
    "DREPS", "FORMAT_NAME", "FORMAT_VERSION", "GUARD_CODES", "NDREPS", "NREPS", "REPS", "EpisodicTrainer",
    "read_model_file",
]  # fmt: skip


#: Numeric codes of the strategies' ``guard`` strings for ``train/guard`` (TensorBoard scalars are
#: numbers). Documented in ``docs/tensorboard.md``; unknown strings are logged as -1.
GUARD_CODES: dict[str, int] = {
    "none": 0,  # the first solution fitted the KL bound
    "backtrack": 1,  # nu_min and xi halved until it fitted
    "attractors-only": 2,  # repulsive clusters dropped (nu = 0) for this update
    "reps": 3,  # attractors dropped too: plain REPS weights
    "interpolate": 4,  # the candidate moved toward the old policy until KL <= epsilon
}

#: Strategy-info keys logged as ``train/<key>`` when the strategy reports them.
#: Rollouts per update when ``n_rollouts`` is not given: the REPS family does best with small batches
#: (docs/benchmarks.md: N = 20 is the best or within 10 % of it on the BBOB groups and the paper's tasks at
#: D = 2–20, with 4N reused rollouts; bbob-largescale at D = 40–80 in docs/algorithm.md).
DEFAULT_ROLLOUTS = 20
_TRAIN_TAGS = {
    key: f"train/{key}"
    for key in ("kl", "eta", "nu", "omega", "n_low", "n_high", "entropy", "ess", "step_size_factor")
}

#: Every rollout ends its episode; one shared read-only array spares an allocation per rollout.
_DONES = np.ones(1, dtype=bool)
_DONES.flags.writeable = False


# ---------------------------------------------------------------------------------------------- trainer
class EpisodicTrainer(TrainerPersistence):
    """Train a Gaussian policy over parameter vectors with an ask/tell strategy, SB3 style.

    :param env: an id string (made with ``gym.make``; ``n_envs > 1`` makes a ``SubprocVecEnv``), a
        ``gymnasium.Env`` or an SB3 ``VecEnv``; one step must be one whole rollout. ``None`` only for a
        model that will just ``predict`` (then ``init_mean`` fixes the dimension; see :meth:`set_env`).
    :param strategy: a registry name (``"reps"``, ``"ndreps"``/``"nreps"``, ``"dreps"``), a strategy class,
        or a strategy instance (see the module docstring).
    :param n_rollouts: rollouts per policy update (N) for strategies that take any batch (the REPS
        family); a strategy with a ``batch_size`` (CMA-ES: its population) fixes the batch itself, see
        :attr:`rollouts_per_update`.
    :param init_mean: initial policy mean (default zeros).
    :param init_std: initial standard deviation, a scalar or one per parameter (covariance diagonal).
    :param tensorboard_log: folder for TensorBoard runs (``None``: no TensorBoard).
    :param seed: seeds the strategy, ``predict``'s sampling and the env, so a seed fixes the whole run.
    :param verbose: 0 silent, 1 prints the logged table every ``log_interval`` updates.
    :param n_envs: sub-processes for an env id (rollouts are spread over them).
    :param env_kwargs: keyword arguments for ``gym.make`` when ``env`` is an id.
    :param log_policy_mean: also evaluate the mean of the policy that drew each batch, in the same call
        (``rollout/policy_mean_reward``): one extra rollout per update, not counted as a timestep.
    :param image_interval: for 2-D policies, log an image of samples, clusters and policy every this many
        updates when TensorBoard is on (0 disables).
    :param rollout_backend: where a batch's rollouts run: ``"local"`` (this process), ``"vector"``
        (``rollout_workers`` processes) or ``"ray"`` (``rollout_workers`` Ray actors, on a cluster after
        ``ray.init(address=...)``); the numbers are the same on each (:mod:`trainers.rollouts`).
    :param rollout_workers: workers of the ``vector`` and ``ray`` backends (default 2, at most 128:
        :data:`dreps_gym.limits.MAX_WORKERS`).
    :param rollout_timeout: seconds one θ's rollout may take (default 600 s,
        :data:`dreps_gym.limits.DEFAULT_ROLLOUT_TIMEOUT`); a ``vector`` or ``ray`` worker past it is
        stopped and the error names the env and the θ (a Ray actor is replaced and its chunk run once
        more first); on the ``local`` backend a wrapped step env is interrupted by a timer in the main
        thread (an env stuck in C code cannot be). Not saved in model files:
        ``load(path, env, rollout_timeout=...)`` sets it.
    :param strategy_params: passed to the strategy (``epsilon``, ``n_reuse``, ...).
    """

    #: Fixed by the thin subclasses (:class:`REPS`, ...); ``None`` lets ``strategy=`` choose.
    _fixed_strategy: str | None = None

    # The saved fields of ``self.state`` (:class:`trainers.state.TrainerState`) as the public attributes
    # users read, SB3's ``num_timesteps`` and ``seed`` among them: ``model.seed`` is ``model.state.seed``.
    n_rollouts: InState[int] = InState()
    seed: InState[int | None] = InState()
    verbose: InState[int] = InState()
    n_envs: InState[int] = InState()
    log_policy_mean: InState[bool] = InState()
    image_interval: InState[int] = InState()
    env_kwargs: InState[dict[str, Any]] = InState()
    rollout_backend: InState[str] = InState()
    rollout_workers: InState[int] = InState()
    init_mean: InState[np.ndarray] = InState()
    init_std: InState[np.ndarray] = InState()
    strategy_params: InState[dict[str, Any]] = InState()
    #: The Gymnasium id of the env (``None`` for an env object without a spec).
    env_id: InState[str | None] = InState()
    num_timesteps: InState[int] = InState()

    def __init__(
        self,
        env: GymLike | None,
        strategy: Any = "dreps",
        n_rollouts: int = DEFAULT_ROLLOUTS,
        init_mean: Any = None,
        init_std: Any = 1.0,
        tensorboard_log: str | None = None,
        seed: int | None = None,
        verbose: int = 0,
        n_envs: int = 1,
        *,
        env_kwargs: Mapping[str, Any] | None = None,
        log_policy_mean: bool = True,
        image_interval: int = 10,
        rollout_backend: str = "local",
        rollout_workers: int | None = None,
        rollout_timeout: float = DEFAULT_ROLLOUT_TIMEOUT,
        **strategy_params: Any,
    ) -> None:
        reject_sb3_policy_form(type(self).__name__, env)
        n_rollouts = check_count(n_rollouts, "n_rollouts", 1, MAX_POPULATION)
        n_envs = check_count(n_envs, "n_envs", 1, MAX_ENVS)
        verbose = check_count(verbose, "verbose", 0)
        seed = None if seed is None else check_count(seed, "seed", 0)
        image_interval = check_count(image_interval, "image_interval", 0)
        if tensorboard_log is not None and not isinstance(tensorboard_log, (str, Path)):
            raise ValueError(f"tensorboard_log must be a folder path or None, got {tensorboard_log!r}")
        self.tensorboard_log = None if tensorboard_log is None else str(tensorboard_log)
        backend, workers = check_rollout_backend(rollout_backend, rollout_workers, n_envs)
        self.rollout_timeout = check_timeout(rollout_timeout)
        #: What a model file holds of this trainer (:mod:`trainers.state`); the env fixes the dimension
        #: of ``init_mean``/``init_std``, so they are empty until :meth:`set_env` has run.
        self.state = TrainerState(
            n_rollouts=n_rollouts, seed=seed, verbose=verbose, n_envs=n_envs,
            log_policy_mean=bool(log_policy_mean), image_interval=image_interval,
            env_kwargs=dict(env_kwargs or {}), rollout_backend=backend, rollout_workers=workers,
            init_mean=np.zeros(0), init_std=np.zeros(0), strategy_params=dict(strategy_params),
            predict_rng=np.random.default_rng(None if seed is None else [seed, 0x5EED]),
        )  # fmt: skip
        self.env: VecEnv | None = None
        self._batch_env: gym.Env | None = None
        self._rollouts: RolloutEvaluator | None = None
        self.action_space: spaces.Box | None = None
        self.observation_space: spaces.Space | None = None
        if env is not None:
            self.set_env(env)
        dim = self._infer_dim(init_mean)
        self.state.init_mean = check_init_mean(init_mean, dim)
        self.state.init_std = check_init_std(init_std, dim)
        self.strategy = self._build_strategy(strategy, self.state.strategy_params)

        self._total_timesteps = 0
        self._num_timesteps_at_start = 0
        self._logger: Logger | None = None
        #: What the logger of :meth:`learn` was made for (verbose, folder, run name); None for another.
        self._logger_key: tuple[int, str | None, str] | None = None
        self._custom_logger = False
        self._env_ready = False
        self._silent_callback = False
        self.start_time = time.time_ns()
        #: The last update's strategy info, and the reward of the mean of the policy that drew its batch
        #: (NaN if not evaluated; :meth:`policy_mean_reward` evaluates the current mean).
        #: Step of the last recorded update while it waits for a dump (see :meth:`learn`).
        self._undumped_step: int | None = None
        self.last_info: dict[str, Any] = {}
        self.last_policy_mean_reward = math.nan

    # ------------------------------------------------------------------ construction helpers
    def _infer_dim(self, init_mean: Any) -> int:
        if self.action_space is not None:
            return int(np.prod(self.action_space.shape))
        if init_mean is None:
            raise ValueError("env is None: pass init_mean so the policy dimension is known")
        return int(np.size(init_mean))

    def _build_strategy(self, strategy: Any, params: dict[str, Any]) -> Any:
        """Make the strategy from a registry name, a class or an instance (see the module docstring)."""
        if self._fixed_strategy is not None:
            strategy = self._fixed_strategy
        mean, cov = self.state.init_mean.copy(), np.diag(self.state.init_std**2)
        return build_strategy(strategy, mean, cov, self.state.seed, params)

    # ------------------------------------------------------------------ environment
    def set_env(self, env: GymLike) -> None:
        """Attach ``env`` (id, ``gym.Env`` or ``VecEnv``); its action space must match the policy."""
        state = self.state
        backend, workers = state.rollout_backend, state.rollout_workers
        try:
            venv, batch_env, n_envs = wrap_env(env, state.n_envs, state.env_kwargs, backend, workers)
        except (TypeError, ValueError) as err:
            if not (isinstance(env, str) and state.env_kwargs):
                raise
            raise ValueError(f"env_kwargs: {err}") from err  # the env refused what env_kwargs asked for
        try:
            self._check_action_space(venv.action_space)
        except ValueError:
            venv.close()  # do not leave sub-processes behind
            raise
        space = venv.action_space
        self.env, self._batch_env, state.n_envs = venv, batch_env, n_envs
        state.env_id = env_id_of(env, venv)
        self._rollouts = make_evaluator(
            venv, batch_env, backend, workers, state.seed, self.rollout_timeout, state.env_id
        )
        self.action_space, self.observation_space = space, venv.observation_space
        self._env_ready = False
        if state.seed is not None:
            self._seed_env(state.seed)

    def _check_action_space(self, space: spaces.Space) -> None:
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"env must have a 1-D Box action space (the parameter vector), got {space}")
        policy_dim = self.state.init_mean.size  # 0 while constructing: the env fixes it
        if policy_dim and space.shape[0] != policy_dim:
            raise ValueError(f"env has {space.shape[0]} parameters but the policy has {policy_dim}")

    def _seed_env(self, seed: int) -> None:
        if self._batch_env is not None:
            self._batch_env.reset(seed=seed)
            self._env_ready = True
        else:
            assert self.env is not None
            self.env.seed(seed)

    def get_env(self) -> VecEnv | None:
        """The training env as a ``VecEnv`` (what SB3 callbacks expect)."""
        return self.env

    def get_vec_normalize_env(self) -> None:
        """SB3 callbacks ask for it; episodic rewards are never normalised here."""
        return None

    # ------------------------------------------------------------------ logging
    @property
    def logger(self) -> Logger:
        if self._logger is None:
            self._logger = sb3_utils.configure_logger(self.state.verbose, None, "", True)
        return self._logger

    def set_logger(self, logger: Logger) -> None:
        """Use a custom SB3 ``Logger`` (kept across ``learn`` calls, as in SB3)."""
        self._logger, self._logger_key = logger, None  # the caller's: never closed here
        self._custom_logger = True

    @property
    def policy(self) -> Any:
        """The strategy's current search distribution (a ``dreps_gym.Gaussian``)."""
        policy = getattr(self.strategy, "policy", None)
        return policy if policy is not None else dreps_gym.Gaussian(self.strategy.mean, self.strategy.cov)

    @property
    def n_updates(self) -> int:
        return self.state.n_updates

    @property
    def rollouts_per_update(self) -> int:
        """The batch asked for next: the strategy's ``batch_size`` if it has one (CMA-ES: its population,
        which grows after an IPOP restart), else ``n_rollouts`` (the REPS family)."""
        return int(getattr(self.strategy, "batch_size", None) or self.state.n_rollouts)

    # ------------------------------------------------------------------ learning
    def learn(
        self,
        total_timesteps: int | float,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> EpisodicTrainer:
        """Run ``total_timesteps`` rollouts (whole batches of :attr:`rollouts_per_update`), return ``self``.

        ``total_timesteps`` may be a float holding an integer (``learn(1e5)``), as SB3 allows. Logs are
        dumped every ``log_interval`` updates and, whatever ``log_interval`` is (0: no periodic dumps),
        always for the run's first update and for the last update of each ``learn`` call, so no curve
        loses its ends. With ``reset_num_timesteps=False`` (e.g. after :meth:`load`) the run continues:
        counters, logger folder and the strategy's state carry on, so splitting a run gives the same
        result as one call.
        """
        total_timesteps = check_count(integral(total_timesteps), "total_timesteps", 1)
        log_interval = check_count(log_interval, "log_interval", 0)
        if self.env is None:
            raise ValueError("this model has no env: pass one to load(path, env=...) or call set_env(env)")
        tb_log_name = tb_log_name or self._run_name()  # in callbacks' locals (StopTrainingOnMaxEpisodes)
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        self._undumped_step = None
        while self.state.num_timesteps < total_timesteps:
            if not self._update(callback, log_interval):
                break
        if self._undumped_step is not None:  # the last update, when log_interval skipped it
            self._dump(self._undumped_step)
            self._undumped_step = None
        callback.on_training_end()
        return self

    def _run_name(self) -> str:
        return str(getattr(self.strategy, "name", type(self.strategy).__name__))

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback,
        reset_num_timesteps: bool,
        tb_log_name: str,
        progress_bar: bool,
    ) -> tuple[int, BaseCallback]:
        """Counters, env reset, logger and callbacks, like SB3's ``BaseAlgorithm._setup_learn``."""
        self.start_time = time.time_ns()
        if reset_num_timesteps:
            self.state.num_timesteps = 0
            self.state.n_updates = 0
        else:
            total_timesteps += self.state.num_timesteps
        if total_timesteps > MAX_COUNT - self.rollouts_per_update:  # a model file never holds more
            raise ValueError(
                f"total_timesteps: {self.state.num_timesteps:,} done plus this call's budget passes 2**53 "
                "rollouts, the most a model counts"
            )
        self._total_timesteps = total_timesteps
        self._num_timesteps_at_start = self.state.num_timesteps
        if not self._env_ready:
            if self._batch_env is not None:
                self._batch_env.reset()
            else:
                assert self.env is not None
                self.env.reset()
            self._env_ready = True
        if not self._custom_logger:
            self._configure_logger(tb_log_name, reset_num_timesteps)
        return total_timesteps, self._init_callback(callback, progress_bar)

    def _configure_logger(self, tb_log_name: str, reset_num_timesteps: bool) -> None:
        """SB3's run folders: a new one (``<name>_<k+1>``) when the run restarts, else the latest one.

        A continued run (``reset_num_timesteps=False``) keeps this model's logger, and so its one event
        file, as long as the folder, the run name and the verbosity are the same: SB3 opens a new event
        file per ``learn`` call, and 1,500 short calls left 1,500 files and 59 MB more RSS. A logger that
        is replaced is closed (its event-file writer and thread with it)."""
        key = (self.state.verbose, self.tensorboard_log, tb_log_name)
        if not reset_num_timesteps and self._logger is not None and self._logger_key == key:
            return
        if self._logger is not None and self._logger_key is not None:
            self._logger.close()
        self._logger = sb3_utils.configure_logger(
            self.state.verbose, self.tensorboard_log, tb_log_name, reset_num_timesteps
        )
        self._logger_key = key

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool) -> BaseCallback:
        """Normalise ``callback`` into one ``BaseCallback`` and add the built-in ones."""
        extra: list[BaseCallback] = []
        if self._wants_image():
            from trainers.callbacks import PolicyImageCallback

            extra.append(PolicyImageCallback(every=self.state.image_interval))
        if progress_bar:
            from trainers.callbacks import RolloutProgressBar

            extra.append(RolloutProgressBar())
        self._silent_callback = callback is None and not extra
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if extra:
            callback = CallbackList([callback, *extra])
        callback.init_callback(self)
        return callback

    def _wants_image(self) -> bool:
        has_tb = any(isinstance(f, TensorBoardOutputFormat) for f in self.logger.output_formats)
        return has_tb and self.state.image_interval > 0 and self.state.init_mean.size == 2

    def _update(self, callback: BaseCallback, log_interval: int) -> bool:
        """One policy update: ask, evaluate, ``on_step`` per rollout, tell, log. False = stop."""
        callback.on_rollout_start()
        t_start = time.perf_counter()
        thetas = np.asarray(self.strategy.ask(self.rollouts_per_update), dtype=np.float64)
        rewards, infos, mean_reward = self._evaluate_with_mean(thetas)
        if self._silent_callback:  # nothing listens: skip the per-rollout calls (and their cost)
            self.state.num_timesteps += len(rewards)
        for k in range(0 if self._silent_callback else len(rewards)):
            self.state.num_timesteps += 1
            callback.update_locals(  # SB3's names (dones, infos) plus the rollout and the whole batch
                {
                    "theta": thetas[k],
                    "reward": rewards[k],
                    "rollout_index": k,
                    "thetas": thetas,
                    "rewards": rewards,
                    "dones": _DONES,
                    "infos": [infos[k]],
                }
            )
            if not callback.on_step():
                return False
        old_mean, old_cov = np.array(self.strategy.mean), np.array(self.strategy.cov)
        t_tell = time.perf_counter()
        info = dict(self.strategy.tell(thetas, rewards) or {})
        update_ms = 1e3 * (time.perf_counter() - t_tell)
        self.state.n_updates += 1
        self.last_info, self.last_policy_mean_reward = info, mean_reward
        self._show_policy(info)
        self._record(rewards, info, mean_reward, old_mean, old_cov, update_ms, time.perf_counter() - t_start)
        callback.update_locals({"info": info, "strategy_info": info, "policy_mean_reward": mean_reward})
        callback.on_rollout_end()
        if self.state.n_updates == 1 or (log_interval > 0 and self.state.n_updates % log_interval == 0):
            self._dump(self.state.num_timesteps)
            self._undumped_step = None
        else:
            self._undumped_step = self.state.num_timesteps
        return True

    def _dump(self, step: int) -> None:
        """Write what was recorded; nothing when a callback (the evaluation) has just dumped it all."""
        if self.logger.name_to_value:
            self.logger.dump(step=step)

    def _show_policy(self, info: Mapping[str, Any]) -> None:
        """Hand a rendering env the new policy and this update's clusters (DREPS' ``clusters_low`` /
        ``clusters_high``), so ``render()`` shows what the last update saw; free when nothing renders."""
        env = self._batch_env.unwrapped if self._batch_env is not None else None
        if env is None or getattr(env, "render_mode", None) is None or not hasattr(env, "set_render_policy"):
            return
        env.set_render_policy(
            self.strategy.mean, self.strategy.cov, info.get("clusters_low", ()), info.get("clusters_high", ())
        )

    # ------------------------------------------------------------------ evaluation paths
    def _evaluate(self, thetas: np.ndarray) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Rewards of each row of ``thetas`` (and infos, unless no callback listens)."""
        assert self._rollouts is not None
        return self._rollouts.evaluate(thetas, with_infos=not self._silent_callback)

    def _evaluate_with_mean(self, thetas: np.ndarray) -> tuple[np.ndarray, list[dict[str, Any]], float]:
        """Evaluate the batch and, in the same call, the mean of the policy that drew it.

        Riding along with the batch makes ``rollout/policy_mean_reward`` nearly free (one more row of a
        batched call instead of a call of its own); the extra rollout is not counted as a timestep.
        """
        if not self.state.log_policy_mean:
            rewards, infos = self._evaluate(thetas)
            return rewards, infos, math.nan
        mean = np.asarray(self.strategy.mean, dtype=np.float64)[None, :]
        rewards, infos = self._evaluate(np.concatenate([thetas, mean]))
        n = len(thetas)
        return rewards[:n], infos[:n], float(rewards[n])

    def policy_mean_reward(self) -> float:
        """Reward of the current policy mean: one rollout now (not counted as a timestep)."""
        if self.env is None:
            raise ValueError("this model has no env: pass one to load(path, env=...) or call set_env(env)")
        mean = np.asarray(self.strategy.mean, dtype=np.float64)[None, :]
        return float(self._evaluate(mean)[0][0])

    def _record(
        self,
        rewards: np.ndarray,
        info: Mapping[str, Any],
        mean_reward: float,
        old_mean: np.ndarray,
        old_cov: np.ndarray,
        update_ms: float,
        update_seconds: float,
    ) -> None:
        """Record every documented tag (``docs/tensorboard.md``) for this update."""
        log = self.logger
        log.record("rollout/ep_rew_mean", float(rewards.sum()) / rewards.size)
        log.record("rollout/ep_rew_max", float(rewards.max()))
        if self.state.log_policy_mean:
            log.record("rollout/policy_mean_reward", mean_reward)
        for key, tag in _TRAIN_TAGS.items():
            value = info.get(key)
            if value is not None:
                log.record(tag, _as_scalar(value))
        if info.get("entropy") is None:  # strategies that do not report them still get these two
            log.record("train/entropy", float(self.policy.entropy()))
        if info.get("kl") is None:
            log.record("train/kl", self._kl_to(old_mean, old_cov))
        if "guard" in info:
            log.record("train/guard", GUARD_CODES.get(str(info["guard"]), -1))
        if info.get("stopped"):  # the strategy's own stop (IPOP exhausted, the step-size cap): from then on
            log.record("train/stopped", 1)
        elapsed = max((time.time_ns() - self.start_time) / 1e9, 1e-12)
        log.record("time/fps", int((self.state.num_timesteps - self._num_timesteps_at_start) / elapsed))
        log.record("time/update_ms", update_ms)
        log.record("time/rollouts_per_s", len(rewards) / max(update_seconds, 1e-12))
        log.record("time/iterations", self.state.n_updates, exclude="tensorboard")
        log.record("time/total_timesteps", self.state.num_timesteps, exclude="tensorboard")

    def _kl_to(self, old_mean: np.ndarray, old_cov: np.ndarray) -> float:
        """KL(new policy || old policy): the step size, for strategies that do not report it."""
        return float(self.policy.kl(dreps_gym.Gaussian(old_mean, old_cov)))

    # ------------------------------------------------------------------ prediction
    def predict(
        self,
        observation: Any = None,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``: the policy mean if ``deterministic``, else a sample from the policy.

        The observation (a constant context here) only fixes the batch size: a single observation gives
        one ``(D,)`` action, a batch of ``n`` observations (as from a ``VecEnv``) gives ``(n, D)``.
        Sampling uses its own generator, so evaluating during training never changes the training run.
        """
        n = self._batch_size(observation)
        count = 1 if n is None else n
        if deterministic:
            actions = np.repeat(np.asarray(self.strategy.mean, dtype=np.float64)[None, :], count, axis=0)
        else:
            actions = self.policy.sample(count, self.state.predict_rng)
        if self.action_space is not None:
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
            actions = actions.astype(self.action_space.dtype, copy=False)
        return (actions[0] if n is None else actions), state

    def _batch_size(self, observation: Any) -> int | None:
        """None for a single (or no) observation, else the number of observations in the batch."""
        if observation is None:
            return None
        obs = np.asarray(observation)
        single_ndim = len(self.observation_space.shape) if self.observation_space is not None else 1
        if obs.ndim <= single_ndim:
            return None
        return int(obs.shape[0])

    def set_random_seed(self, seed: int | None = None) -> None:
        """SB3's ``set_random_seed``: re-seed the strategy, ``predict``'s sampling, the env and its space.

        ``None`` does nothing, as in SB3. From here on, two models re-seeded alike draw alike.
        """
        if seed is None:
            return
        self.state.seed = seed = check_count(seed, "seed", 0)
        rng = getattr(self.strategy, "_rng", None)
        if isinstance(rng, np.random.Generator):  # seeded in place: pycma's sampler holds this generator
            rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        self.state.predict_rng = np.random.default_rng([seed, 0x5EED])
        if self.action_space is not None:
            self.action_space.seed(seed)
        if self.env is not None:
            self._seed_env(seed)


def _as_scalar(value: Any) -> float:
    """A logged number: per-cluster multipliers (arrays) are logged as their sum, e.g. nu = Σ nu_i."""
    if isinstance(value, (float, int)):  # the common cases, without numpy's dispatch cost
        return float(value)
    if isinstance(value, np.ndarray):
        return float(value.sum())
    return float(np.sum(value)) if np.ndim(value) else float(value)


# ---------------------------------------------------------------------------------------------- thin classes
class REPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="reps"`` (paper eq. 2–3, with sample reuse)."""

    _fixed_strategy = "reps"

    def __init__(self, env: GymLike | None, n_rollouts: int = DEFAULT_ROLLOUTS, **kwargs: Any) -> None:
        reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


class NDREPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="ndreps"``: DREPS with repulsive clusters only."""

    _fixed_strategy = "ndreps"

    def __init__(self, env: GymLike | None, n_rollouts: int = DEFAULT_ROLLOUTS, **kwargs: Any) -> None:
        reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


#: The paper's second name for nDREPS.
NREPS = NDREPS


class DREPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="dreps"``: repulsive and attractive clusters."""

    _fixed_strategy = "dreps"

    def __init__(self, env: GymLike | None, n_rollouts: int = DEFAULT_ROLLOUTS, **kwargs: Any) -> None:
        reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


def _spell_out_parameters(trainer: type[EpisodicTrainer]) -> None:
    """Give a thin class the signature and docstring a user reads with ``help()``: the trainer's own
    arguments and, as keyword-only ones with their defaults, its strategy's (``epsilon``, ``n_reuse``,
    ...), which ``**kwargs`` would otherwise hide. The code path stays the one of :class:`EpisodicTrainer`."""
    import inspect

    from trainers.strategies import STRATEGIES

    strategy = STRATEGIES[str(trainer._fixed_strategy)]
    own = [
        p
        for p in inspect.signature(EpisodicTrainer.__init__).parameters.values()
        if p.name != "strategy" and p.kind is not inspect.Parameter.VAR_KEYWORD
    ]
    extra = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default)
        for name, default in getattr(strategy, "defaults", {}).items()
        if name not in {p.name for p in own}
    ]
    trainer.__init__.__signature__ = inspect.Signature([*own, *extra])  # type: ignore[attr-defined]
    trainer.__doc__ = (
        f"{trainer.__doc__}\n\n"
        f"Every argument of :class:`EpisodicTrainer` but ``strategy``, and the strategy's own parameters "
        f"(:class:`{strategy.__module__}.{strategy.__name__}`):\n\n{inspect.getdoc(strategy)}"
    )


for _thin in (REPS, NDREPS, DREPS):
    _spell_out_parameters(_thin)
