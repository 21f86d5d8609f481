"""The SB3-style trainer: rollouts, callbacks, logging and persistence around an ask/tell strategy.

A strategy (REPS, nDREPS, DREPS, CMA-ES, your own) only proposes parameter vectors and learns from their
rewards. :class:`EpisodicTrainer` owns everything else and mimics ``stable_baselines3``'s ``BaseAlgorithm``
closely enough that SB3's own callbacks (``EvalCallback``, ``StopTrainingOnRewardThreshold``,
``CheckpointCallback``, ``CallbackList``, ``ProgressBarCallback``) and ``evaluate_policy`` work unchanged:

* one timestep is one rollout (one episode of a parameter-space episodic env);
* ``callback.on_step()`` runs once per rollout, ``on_rollout_end()`` once per policy update;
* ``get_env()`` returns a ``VecEnv``, ``logger`` is SB3's ``Logger``, ``predict`` has SB3's signature.

One update: ``ask(rollouts_per_update)`` (the strategy's ``batch_size`` if it has one, as CMA-ES does,
else ``n_rollouts``); evaluate the batch — in one call through the env's batched path
(``env.unwrapped.evaluate_batch``, every :class:`envs.episodic.EpisodicEnv`) when the env is a single env
that has one, else by stepping the ``VecEnv`` ``num_envs`` rollouts at a time (``n_envs > 1`` with an id
makes a ``SubprocVecEnv``; the last chunk is padded and the padding's results dropped); then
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
  ``kl, eta, nu, omega, n_low, n_high, guard, ess, entropy`` are logged when present;
* ``mean`` and ``cov`` — the current Gaussian search distribution (``predict`` uses them);
* optional: ``get_state() -> (json_dict, arrays_dict)`` / ``set_state(json_dict, arrays_dict)`` so that
  ``save``/``load`` resume it exactly, ``name`` for TensorBoard run names, and ``batch_size`` (the number
  of samples it wants per ``ask``) when it, not the trainer, fixes the batch.

The model-file format (a zip of JSON and ``.npz`` data, never a pickle) lives in
:mod:`trainers.save_util`; this module holds the training loop and SB3's surface around it.

Subclassing :class:`trainers.base_strategy.Strategy` gives ``ask``, ``policy`` and the persistence for free.
"""

from __future__ import annotations

import copy
import functools
import inspect
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common import utils as sb3_utils
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    ConvertCallback,
)
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import dreps_gym
from trainers.save_util import (  # FORMAT_*, read_model_file: re-exported from here, as before
    FORMAT_NAME,
    FORMAT_VERSION,
    PathOrFile,
    check_strategy_arrays,
    describe,
    field_errors,
    read_model_archive,
    read_model_file,
    write_model_file,
)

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
_TRAIN_TAGS = {
    key: f"train/{key}"
    for key in ("kl", "eta", "nu", "omega", "n_low", "n_high", "entropy", "ess", "step_size_factor")
}

GymLike = str | gym.Env | VecEnv
#: Key of the JSON part of the strategy's state in :meth:`EpisodicTrainer.get_parameters`.
_STATE_KEY = "state"
#: Every rollout ends its episode; one shared read-only array spares an allocation per rollout.
_DONES = np.ones(1, dtype=bool)
_DONES.flags.writeable = False


# ---------------------------------------------------------------------------------------------- helpers
#: Prefix of the env's observation-normaliser arrays in a model file.
_NORMALIZER = "env.normalizer."


def importable_id(env_id: str) -> str:
    """``module:id`` form of ``env_id``, so a fresh worker process registers the id before making it.

    Gymnasium imports ``module`` when an id reads ``module:id``; plain ids get ``dreps_gym:`` (which
    registers ours and leaves Gymnasium's own ids working). Ids that already name a module are kept.
    """
    return env_id if ":" in env_id else f"dreps_gym:{env_id}"


def _integral(value: Any) -> Any:
    """``1e5`` -> ``100000`` (SB3 accepts float budgets); other values are left for the check to judge."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _strategy_registry() -> dict[str, type]:
    from trainers.strategies import STRATEGIES

    return dict(STRATEGIES)


def _canonical_name(name: str) -> str:
    """Registry key for ``name`` (``nreps`` and ``ndreps`` are the same strategy)."""
    key = name.lower()
    return "ndreps" if key == "nreps" else key


def _accepted_params(cls: type) -> set[str] | None:
    """Keyword parameters ``cls(mean, cov, seed, ...)`` accepts, or None if unknown (``**kwargs``).

    The built-in strategies take ``**params`` but list their keys in a ``defaults`` dict.
    """
    defaults = getattr(cls, "defaults", None)
    if isinstance(defaults, Mapping):
        return set(defaults)
    params = inspect.signature(cls).parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return {p.name for p in params} - {"mean", "cov", "seed"}


def _reject_sb3_policy_form(cls_name: str, env: Any) -> None:
    """SB3 takes ``Algo("MlpPolicy", env)``; here there is no policy network, the env comes first."""
    if isinstance(env, str) and env.endswith("Policy"):
        raise TypeError(
            f"{cls_name}({env!r}, env) is SB3's form with a policy network; here the policy is the Gaussian "
            f"search distribution and the env comes first: {cls_name}(env, ...)"
        )


def _env_id(env: Any, venv: VecEnv) -> str | None:
    """The Gymnasium id behind ``env`` (an id string, an env with a spec, or a one-env VecEnv)."""
    if isinstance(env, str):
        return env
    inner = env.envs[0] if isinstance(env, DummyVecEnv) and env.num_envs == 1 else env
    spec = getattr(inner, "spec", None)
    return spec.id if spec is not None else None


def _has_strategy_interface(obj: Any) -> bool:
    return all(hasattr(obj, attr) for attr in ("ask", "tell", "mean", "cov"))


def _workers_have_batch(venv: VecEnv) -> bool:
    """True for a ``SubprocVecEnv`` whose envs all have the batched path (see ``_evaluate_in_workers``)."""
    if not isinstance(venv, SubprocVecEnv) or not venv.has_attr("supports_batch"):
        return False
    return all(bool(flag) for flag in venv.get_attr("supports_batch")) and venv.has_attr("evaluate_batch")


def _is_batch_env(env: gym.Env) -> bool:
    unwrapped = env.unwrapped
    return bool(getattr(unwrapped, "supports_batch", False)) and hasattr(unwrapped, "evaluate_batch")


# ---------------------------------------------------------------------------------------------- trainer
class EpisodicTrainer:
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
    :param strategy_params: passed to the strategy (``epsilon``, ``n_reuse``, ...).
    """

    #: Fixed by the thin subclasses (:class:`REPS`, ...); ``None`` lets ``strategy=`` choose.
    _fixed_strategy: str | None = None

    def __init__(
        self,
        env: GymLike | None,
        strategy: Any = "dreps",
        n_rollouts: int = 100,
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
        **strategy_params: Any,
    ) -> None:
        _reject_sb3_policy_form(type(self).__name__, env)
        self.n_rollouts = _check_int(n_rollouts, "n_rollouts", 1)
        self.n_envs = _check_int(n_envs, "n_envs", 1)
        self.verbose = _check_int(verbose, "verbose", 0)
        self.seed = None if seed is None else _check_int(seed, "seed", 0)
        self.image_interval = _check_int(image_interval, "image_interval", 0)
        if tensorboard_log is not None and not isinstance(tensorboard_log, (str, Path)):
            raise ValueError(f"tensorboard_log must be a folder path or None, got {tensorboard_log!r}")
        self.tensorboard_log = None if tensorboard_log is None else str(tensorboard_log)
        self.log_policy_mean = bool(log_policy_mean)
        self.env_kwargs = dict(env_kwargs or {})

        self.env: VecEnv | None = None
        #: The Gymnasium id of the env (saved in model files; ``None`` for an env object without a spec).
        self.env_id: str | None = None
        self._batch_env: gym.Env | None = None
        self._subproc_batch = False
        self.action_space: spaces.Box | None = None
        self.observation_space: spaces.Space | None = None
        if env is not None:
            self.set_env(env)
        dim = self._infer_dim(init_mean)
        self.init_mean = self._check_init_mean(init_mean, dim)
        self.init_std = self._check_init_std(init_std, dim)
        self.strategy_params = dict(strategy_params)
        self.strategy = self._build_strategy(strategy, self.strategy_params)

        self.num_timesteps = 0
        self._total_timesteps = 0
        self._num_timesteps_at_start = 0
        self._n_updates = 0
        self._logger: Logger | None = None
        self._custom_logger = False
        self._env_ready = False
        self._silent_callback = False
        self.start_time = time.time_ns()
        self._predict_rng = np.random.default_rng(None if self.seed is None else [self.seed, 0x5EED])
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

    @staticmethod
    def _check_init_mean(init_mean: Any, dim: int) -> np.ndarray:
        if init_mean is None:
            return np.zeros(dim)
        mean = np.asarray(init_mean, dtype=np.float64)
        if mean.ndim == 0:
            mean = np.full(dim, float(mean))
        if mean.shape != (dim,) or not np.all(np.isfinite(mean)):
            raise ValueError(f"init_mean must be a finite vector of length {dim}, got shape {mean.shape}")
        return mean

    @staticmethod
    def _check_init_std(init_std: Any, dim: int) -> np.ndarray:
        try:
            std = np.asarray(init_std, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"init_std must be a positive number or vector, got {init_std!r}") from None
        if std.ndim == 0:
            std = np.full(dim, float(std))
        if std.shape != (dim,) or not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise ValueError(
                f"init_std must be positive and finite (a scalar or length {dim}), got {init_std!r}"
            )
        return std

    def _build_strategy(self, strategy: Any, params: dict[str, Any]) -> Any:
        """Make the strategy from a registry name, a class or an instance (see the module docstring)."""
        if self._fixed_strategy is not None:
            strategy = self._fixed_strategy
        mean, cov = self.init_mean.copy(), np.diag(self.init_std**2)
        if isinstance(strategy, str):
            registry = _strategy_registry()
            key = _canonical_name(strategy)
            if key not in registry:
                raise ValueError(f"unknown strategy {strategy!r}; available: {sorted(registry)}")
            self._check_params(registry[key], key, params)
            from trainers.strategies import make_strategy

            return make_strategy(key, mean, cov, seed=self.seed, **params)
        if isinstance(strategy, type):
            if not all(hasattr(strategy, attr) for attr in ("ask", "tell")):
                raise TypeError(f"strategy class {strategy.__name__} has no ask/tell: not a strategy")
            self._check_params(strategy, strategy.__name__, params)
            return strategy(mean, cov, seed=self.seed, **params)
        if not _has_strategy_interface(strategy):
            raise TypeError(
                "strategy must be a registry name, a strategy class or an object with ask, tell, mean and "
                f"cov; got {type(strategy).__name__} {strategy!r}"
            )
        if params:
            raise ValueError(f"strategy parameters {sorted(params)} cannot be applied to a strategy instance")
        if np.size(strategy.mean) != mean.size:
            raise ValueError(f"strategy has dimension {np.size(strategy.mean)} but the env needs {mean.size}")
        return strategy

    @staticmethod
    def _check_params(cls: type, name: str, params: Mapping[str, Any]) -> None:
        accepted = _accepted_params(cls)
        unknown = sorted(set(params) - accepted) if accepted is not None else []
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {unknown} for strategy {name!r}; accepted: {sorted(accepted)}"
            )

    # ------------------------------------------------------------------ environment
    def set_env(self, env: GymLike) -> None:
        """Attach ``env`` (id, ``gym.Env`` or ``VecEnv``); its action space must match the policy."""
        venv, batch_env = self._wrap_env(env)
        try:
            self._check_action_space(venv.action_space)
        except ValueError:
            venv.close()  # do not leave sub-processes behind
            raise
        space = venv.action_space
        self.env, self._batch_env = venv, batch_env
        self.env_id = _env_id(env, venv)
        self._subproc_batch = batch_env is None and _workers_have_batch(venv)
        self.action_space, self.observation_space = space, venv.observation_space
        self._env_ready = False
        if self.seed is not None:
            self._seed_env(self.seed)

    def _check_action_space(self, space: spaces.Space) -> None:
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"env must have a 1-D Box action space (the parameter vector), got {space}")
        policy_dim = self.init_mean.size if hasattr(self, "init_mean") else None  # None while constructing
        if policy_dim is not None and space.shape[0] != policy_dim:
            raise ValueError(f"env has {space.shape[0]} parameters but the policy has {policy_dim}")

    def _wrap_env(self, env: GymLike) -> tuple[VecEnv, gym.Env | None]:
        """Return the ``VecEnv`` callbacks see, and the env whose batched path we use (or None)."""
        if isinstance(env, str):
            factory = functools.partial(gym.make, importable_id(env), **self.env_kwargs)
            if self.n_envs > 1:
                return SubprocVecEnv([factory] * self.n_envs), None
            env = factory()
        if isinstance(env, VecEnv):
            if self.n_envs not in (1, env.num_envs):
                raise ValueError(f"n_envs={self.n_envs} but the VecEnv has {env.num_envs} envs")
            self.n_envs = env.num_envs
            inner = env.envs[0] if isinstance(env, DummyVecEnv) and env.num_envs == 1 else None
            return env, inner if inner is not None and _is_batch_env(inner) else None
        if isinstance(env, gym.Env):
            if self.n_envs > 1:
                raise ValueError("n_envs > 1 needs an env id string (or pass your own VecEnv)")
            return DummyVecEnv([lambda: env]), env if _is_batch_env(env) else None
        raise ValueError(
            f"env must be an id string, a gymnasium.Env or an SB3 VecEnv, got {type(env).__name__}"
        )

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
            self._logger = sb3_utils.configure_logger(self.verbose, None, "", True)
        return self._logger

    def set_logger(self, logger: Logger) -> None:
        """Use a custom SB3 ``Logger`` (kept across ``learn`` calls, as in SB3)."""
        self._logger = logger
        self._custom_logger = True

    @property
    def policy(self) -> Any:
        """The strategy's current search distribution (a ``dreps_gym.Gaussian``)."""
        policy = getattr(self.strategy, "policy", None)
        return policy if policy is not None else dreps_gym.Gaussian(self.strategy.mean, self.strategy.cov)

    @property
    def n_updates(self) -> int:
        return self._n_updates

    @property
    def rollouts_per_update(self) -> int:
        """The batch asked for next: the strategy's ``batch_size`` if it has one (CMA-ES: its population,
        which grows after an IPOP restart), else ``n_rollouts`` (the REPS family)."""
        return int(getattr(self.strategy, "batch_size", None) or self.n_rollouts)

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
        total_timesteps = _check_int(_integral(total_timesteps), "total_timesteps", 1)
        log_interval = _check_int(log_interval, "log_interval", 0)
        if self.env is None:
            raise ValueError("this model has no env: pass one to load(path, env=...) or call set_env(env)")
        tb_log_name = tb_log_name or self._run_name()  # in callbacks' locals (StopTrainingOnMaxEpisodes)
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        self._undumped_step = None
        while self.num_timesteps < total_timesteps:
            if not self._update(callback, log_interval):
                break
        if self._undumped_step is not None:  # the last update, when log_interval skipped it
            self.logger.dump(step=self._undumped_step)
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
            self.num_timesteps = 0
            self._n_updates = 0
        else:
            total_timesteps += self.num_timesteps
        self._total_timesteps = total_timesteps
        self._num_timesteps_at_start = self.num_timesteps
        if not self._env_ready:
            if self._batch_env is not None:
                self._batch_env.reset()
            else:
                assert self.env is not None
                self.env.reset()
            self._env_ready = True
        if not self._custom_logger:
            self._logger = sb3_utils.configure_logger(
                self.verbose, self.tensorboard_log, tb_log_name, reset_num_timesteps
            )
        return total_timesteps, self._init_callback(callback, progress_bar)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool) -> BaseCallback:
        """Normalise ``callback`` into one ``BaseCallback`` and add the built-in ones."""
        extra: list[BaseCallback] = []
        if self._wants_image():
            from trainers.callbacks import PolicyImageCallback

            extra.append(PolicyImageCallback(every=self.image_interval))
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
        return has_tb and self.image_interval > 0 and self.init_mean.size == 2

    def _update(self, callback: BaseCallback, log_interval: int) -> bool:
        """One policy update: ask, evaluate, ``on_step`` per rollout, tell, log. False = stop."""
        callback.on_rollout_start()
        t_start = time.perf_counter()
        thetas = np.asarray(self.strategy.ask(self.rollouts_per_update), dtype=np.float64)
        rewards, infos, mean_reward = self._evaluate_with_mean(thetas)
        if self._silent_callback:  # nothing listens: skip the per-rollout calls (and their cost)
            self.num_timesteps += len(rewards)
        for k in range(0 if self._silent_callback else len(rewards)):
            self.num_timesteps += 1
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
        self._n_updates += 1
        self.last_info, self.last_policy_mean_reward = info, mean_reward
        self._show_policy(info)
        self._record(rewards, info, mean_reward, old_mean, old_cov, update_ms, time.perf_counter() - t_start)
        callback.update_locals({"info": info, "strategy_info": info, "policy_mean_reward": mean_reward})
        callback.on_rollout_end()
        if self._n_updates == 1 or (log_interval > 0 and self._n_updates % log_interval == 0):
            self.logger.dump(step=self.num_timesteps)
            self._undumped_step = None
        else:
            self._undumped_step = self.num_timesteps
        return True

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
        """Rewards of each row of ``thetas``: the env's batched path if it has one, else the VecEnv."""
        if self._batch_env is not None:
            rewards, info = self._batch_env.unwrapped.evaluate_batch(thetas)
        elif self._subproc_batch:
            rewards, info = self._evaluate_in_workers(thetas)
        else:
            return self._evaluate_vec(thetas)
        infos = [] if self._silent_callback else _split_info(info, len(thetas))
        return np.asarray(rewards, dtype=np.float64), infos

    def _evaluate_in_workers(self, thetas: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Split the batch over the ``SubprocVecEnv`` workers, each using its env's batched path.

        All workers run at once: one message each way per worker and update, instead of one per rollout.
        It speaks SB3's worker protocol (the ``env_method`` command), as ``SubprocVecEnv.env_method`` does,
        but with a different chunk for each worker.
        """
        assert isinstance(self.env, SubprocVecEnv)
        jobs = [
            (remote, chunk)
            for remote, chunk in zip(self.env.remotes, np.array_split(thetas, self.env.num_envs), strict=True)
            if len(chunk)
        ]
        for remote, chunk in jobs:
            remote.send(("env_method", ("evaluate_batch", (chunk,), {})))
        try:
            results = [remote.recv() for remote, _ in jobs]
        except (EOFError, ConnectionError) as err:
            raise RuntimeError(
                "a SubprocVecEnv worker died in evaluate_batch (its traceback is above)"
            ) from err
        rewards = np.concatenate([np.asarray(r, dtype=np.float64) for r, _ in results])
        keys = set.intersection(*(set(info) for _, info in results))
        info = {key: np.concatenate([np.asarray(i[key]) for _, i in results]) for key in sorted(keys)}
        return rewards, info

    def _evaluate_vec(self, thetas: np.ndarray) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Step the VecEnv ``num_envs`` rollouts at a time (padding the last chunk, results dropped)."""
        assert self.env is not None
        n_envs = self.env.num_envs
        rewards: list[np.ndarray] = []
        infos: list[dict[str, Any]] = []
        for start in range(0, len(thetas), n_envs):
            chunk = thetas[start : start + n_envs]
            actions = np.concatenate([chunk, np.repeat(chunk[-1:], n_envs - len(chunk), axis=0)])
            _, reward, dones, info = self.env.step(actions)
            if not np.all(dones):
                raise RuntimeError(
                    "an episode lasted more than one step: EpisodicTrainer needs envs where one step is one "
                    "whole rollout (see envs.episodic.EpisodicEnv)"
                )
            rewards.append(np.asarray(reward, dtype=np.float64)[: len(chunk)])
            infos.extend(info[: len(chunk)])
        return np.concatenate(rewards), infos

    def _evaluate_with_mean(self, thetas: np.ndarray) -> tuple[np.ndarray, list[dict[str, Any]], float]:
        """Evaluate the batch and, in the same call, the mean of the policy that drew it.

        Riding along with the batch makes ``rollout/policy_mean_reward`` nearly free (one more row of a
        batched call instead of a call of its own); the extra rollout is not counted as a timestep.
        """
        if not self.log_policy_mean:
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
        if self.log_policy_mean:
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
        elapsed = max((time.time_ns() - self.start_time) / 1e9, 1e-12)
        log.record("time/fps", int((self.num_timesteps - self._num_timesteps_at_start) / elapsed))
        log.record("time/update_ms", update_ms)
        log.record("time/rollouts_per_s", len(rewards) / max(update_seconds, 1e-12))
        log.record("time/iterations", self._n_updates, exclude="tensorboard")
        log.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")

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
            actions = self.policy.sample(count, self._predict_rng)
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

    # ------------------------------------------------------------------ persistence (format: save_util)
    def save(self, path: PathOrFile) -> None:
        """Write the model file (see :mod:`trainers.save_util`) to a path or a binary file object.

        Like SB3, ``.zip`` is appended to a path without it. The env is not saved (pass it to :meth:`load`).
        """
        data, arrays = self._get_save_data()
        write_model_file(path, data, arrays, f"dreps_gym {dreps_gym.__version__}")

    def _get_save_data(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        strategy_data, strategy_arrays = self._strategy_state()
        data = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "dreps_gym_version": dreps_gym.__version__,
            "trainer_class": type(self).__name__,
            "strategy": {
                "name": getattr(self.strategy, "name", None),
                "class": f"{type(self.strategy).__module__}:{type(self.strategy).__qualname__}",
                "params": self.strategy_params,
                "state": strategy_data,
            },
            "hyperparameters": {
                "n_rollouts": self.n_rollouts,
                "seed": self.seed,
                "verbose": self.verbose,
                "n_envs": self.n_envs,
                "tensorboard_log": self.tensorboard_log,
                "log_policy_mean": self.log_policy_mean,
                "image_interval": self.image_interval,
                "env_kwargs": self.env_kwargs,
            },
            "env_id": self.env_id,
            "num_timesteps": self.num_timesteps,
            "n_updates": self._n_updates,
            "predict_rng": self._predict_rng.bit_generator.state,
        }
        arrays = {"init_mean": self.init_mean, "init_std": self.init_std}
        arrays.update({f"strategy.{key}": np.asarray(value) for key, value in strategy_arrays.items()})
        normalizer = self._env_with("get_normalizer_state")
        if normalizer is not None:  # e.g. the linear policy's running observation statistics (ARS V2)
            state = normalizer.get_normalizer_state()
            arrays.update({f"{_NORMALIZER}{key}": np.asarray(value) for key, value in state.items()})
        return data, arrays

    def _env_with(self, method: str) -> Any:
        """The in-process env (unwrapped) when it has ``method``, else None (SubprocVecEnv workers keep
        their own state, which a model file cannot hold)."""
        env = self._batch_env.unwrapped if self._batch_env is not None else None
        return env if env is not None and callable(getattr(env, method, None)) else None

    def _strategy_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        if not (hasattr(self.strategy, "get_state") and hasattr(self.strategy, "set_state")):
            raise TypeError(
                f"{type(self.strategy).__name__} has no get_state/set_state, so it cannot be saved"
            )
        return self.strategy.get_state()

    @classmethod
    def load(
        cls,
        path: PathOrFile,
        env: GymLike | None = None,
        device: Any = "auto",
        custom_objects: Mapping[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> EpisodicTrainer:
        """Rebuild a model saved by :meth:`save`; ``learn(..., reset_num_timesteps=False)`` continues it.

        SB3's signature: ``device`` is accepted and ignored (everything runs on the CPU in numpy);
        ``custom_objects`` and ``kwargs`` override saved settings (e.g. ``tensorboard_log``, ``verbose``);
        ``print_system_info`` prints the saved and the current system info as SB3 does; ``force_reset`` is
        accepted (the env is always reset before training: an episode is one step, none is half done).
        ``strategy=`` may name the saved strategy (or pass its class or an instance of it, e.g. for a
        class that cannot be imported); another strategy is refused. Any flaw in the file raises one
        ``ValueError`` naming the file and the field.
        """
        del device, force_reset  # accepted for SB3 compatibility (see the docstring)
        data, arrays, saved_info = read_model_archive(path)
        name = describe(path)
        if print_system_info:
            print("== CURRENT SYSTEM INFO ==")
            sb3_utils.get_system_info()
            print("== SAVED MODEL SYSTEM INFO ==")
            print(saved_info or "(this model file has no system info)")
        settings = {**data["hyperparameters"], **dict(custom_objects or {}), **kwargs}
        if "n_envs" not in settings or ("n_envs" not in kwargs and not isinstance(env, str)):
            settings["n_envs"] = 1  # sub-processes are only made from an id; a given env is used as it is
        strat = data["strategy"]
        strategy, params = cls._strategy_to_load(name, strat, settings.pop("strategy", None))
        if cls._fixed_strategy is None:
            settings["strategy"] = strategy
        elif _canonical_name(str(strat.get("name"))) != _canonical_name(cls._fixed_strategy):
            raise ValueError(f"{name} holds a {strat.get('name')!r} model; load it with EpisodicTrainer.load")
        with field_errors(name, "hyperparameters"):
            model = cls(env, init_mean=arrays["init_mean"], init_std=arrays["init_std"], **settings, **params)
        model._restore(name, data, arrays)
        return model

    def _restore(self, name: str, data: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        """Put a file's strategy state, counters and generator state into this freshly built model."""
        strategy_arrays = {k[len("strategy.") :]: v for k, v in arrays.items() if k.startswith("strategy.")}
        _, reference = self._strategy_state()
        check_strategy_arrays(name, strategy_arrays, reference, self.init_mean.size)
        with field_errors(name, "strategy.state"):
            self.strategy.set_state(data["strategy"]["state"], strategy_arrays)
        self.num_timesteps = int(data["num_timesteps"])
        self._n_updates = int(data["n_updates"])
        with field_errors(name, "predict_rng"):
            self._predict_rng.bit_generator.state = data["predict_rng"]
        saved_id = data.get("env_id")
        if self.env_id is None and isinstance(saved_id, str):
            self.env_id = saved_id
        self._restore_normalizer(name, arrays)

    def _restore_normalizer(self, name: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Put a saved observation normaliser back into the env, after ``set_env``'s seeded reset (which
        empties it); a file without one leaves the env's as it is."""
        state = {k[len(_NORMALIZER) :]: v for k, v in arrays.items() if k.startswith(_NORMALIZER)}
        env = self._env_with("set_normalizer_state")
        if state and env is not None:
            with field_errors(name, "env.normalizer"):
                env.set_normalizer_state(state)

    @classmethod
    def _strategy_to_load(
        cls, name: str, strat: Mapping[str, Any], requested: Any
    ) -> tuple[Any, dict[str, Any]]:
        """The strategy to build for a saved one, and its parameters; another strategy is an error."""
        saved = strat.get("name")
        params = dict(strat["params"])
        if requested is None:
            return cls._saved_strategy(name, strat), params
        saved_class = str(strat["class"]).partition(":")[2]
        if isinstance(requested, str):
            same = isinstance(saved, str) and _canonical_name(requested) == _canonical_name(saved)
        else:
            kind = requested if isinstance(requested, type) else type(requested)
            same = kind.__qualname__ == saved_class
        if not same:
            raise ValueError(
                f"{name} holds a {saved!r} model ({saved_class}); strategy={requested!r} cannot load it "
                "(omit strategy= to rebuild the saved one)"
            )
        return requested, (params if isinstance(requested, str | type) else {})

    @staticmethod
    def _saved_strategy(name: str, strat: Mapping[str, Any]) -> Any:
        """The registry name of the saved strategy, else its class, looked up as ``module:qualname``.

        The module must already be imported: a model file never makes Python import (run) a module, so a
        class of your own is found once the code that defines it is loaded, or pass it as ``strategy=``.
        """
        saved = strat.get("name")
        if isinstance(saved, str) and _canonical_name(saved) in _strategy_registry():
            return saved
        module_name, _, qualname = str(strat["class"]).partition(":")
        obj: Any = sys.modules.get(module_name)
        for part in qualname.split(".") if obj is not None else ():
            obj = getattr(obj, part, None)
        if not isinstance(obj, type) or not all(hasattr(obj, a) for a in ("ask", "tell", "set_state")):
            raise ValueError(
                f"{name}: strategy.class: {strat['class']} is not a strategy class of an imported module; "
                "import the module that defines it, or pass the class or an instance as strategy="
            )
        return obj

    # ------------------------------------------------------------------ SB3's parameter API
    def get_parameters(self) -> dict[str, dict[str, Any]]:
        """SB3's ``get_parameters``: ``{"policy": {"mean", "cov"}, "strategy": {its arrays, "state"}}``.

        ``strategy`` holds the strategy's state arrays plus, under ``"state"``, the JSON part of its state
        (counters, generator state) — as SB3's optimizer ``state_dict`` mixes tensors and plain values.
        Copies, so changing them changes nothing until :meth:`set_parameters`.
        """
        data, arrays = self._strategy_state()
        if _STATE_KEY in arrays:
            raise TypeError(f"{type(self.strategy).__name__} has an array named {_STATE_KEY!r}")
        policy = {"mean": np.array(self.policy.mean), "cov": np.array(self.policy.cov)}
        strategy = {k: np.array(v) for k, v in arrays.items()}
        strategy[_STATE_KEY] = copy.deepcopy(data)
        return {"policy": policy, "strategy": strategy}

    def set_parameters(
        self,
        load_path_or_dict: PathOrFile | Mapping[str, Any],
        exact_match: bool = True,
        device: Any = "auto",
    ) -> None:
        """SB3's ``set_parameters`` from :meth:`get_parameters`'s dict or from a model file.

        ``exact_match=True`` needs every entry of :meth:`get_parameters`; with False only the given ones
        change. ``policy`` arrays set the strategy's ``mean``/``cov`` (a strategy whose policy follows
        from more state, e.g. CMA-ES, refuses a policy its state does not reproduce: set its ``strategy``
        entries instead). Bad values raise a ``ValueError`` naming them and leave the model unchanged.
        ``device`` is accepted and ignored, as SB3 does on the CPU.
        """
        del device
        name = "set_parameters"
        if isinstance(load_path_or_dict, Mapping):
            params = {k: dict(v) for k, v in load_path_or_dict.items() if isinstance(v, Mapping)}
            if len(params) != len(load_path_or_dict):
                raise ValueError("set_parameters: the dict must map 'policy'/'strategy' to dicts")
        else:
            name = describe(load_path_or_dict)
            data, file_arrays = read_model_file(load_path_or_dict)
            strategy = {k[9:]: v for k, v in file_arrays.items() if k.startswith("strategy.")}
            policy = {k: strategy[k] for k in ("mean", "cov") if k in strategy}
            params = {"policy": policy, "strategy": {**strategy, _STATE_KEY: data["strategy"]["state"]}}
        self._apply_parameters(name, params, exact_match)

    def _apply_parameters(
        self, name: str, params: Mapping[str, Mapping[str, Any]], exact_match: bool
    ) -> None:
        """With the strategy's ``state`` given, its arrays replace the current ones (their set may differ,
        e.g. CMA-ES before and after its first update); without it, they are merged into them."""
        current = self.get_parameters()
        old_data = current["strategy"].pop(_STATE_KEY)
        given = dict(params.get("strategy", {}))
        full = _STATE_KEY in given
        unknown = sorted(set(params) - set(current)) + sorted(
            f"policy.{k}" for k in set(params.get("policy", {})) - set(current["policy"])
        )
        if not full:
            unknown += sorted(f"strategy.{k}" for k in set(given) - set(current["strategy"]))
        if unknown:
            raise ValueError(f"{name}: unknown parameter(s) {unknown}; expected {self._parameter_names()}")
        missing = sorted(f"policy.{k}" for k in set(current["policy"]) - set(params.get("policy", {})))
        if exact_match and (missing or not full):
            missing += [] if full else ["strategy.state"]
            raise ValueError(f"{name}: missing parameter(s) {missing} (exact_match=True)")
        data = given.pop(_STATE_KEY, old_data)
        if not isinstance(data, Mapping):
            raise ValueError(f"{name}: strategy.state must be a mapping, got {type(data).__name__}")
        arrays = {**({} if full else current["strategy"]), **given, **params.get("policy", {})}
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        check_strategy_arrays(name, arrays, current["strategy"], self.init_mean.size)
        try:
            with field_errors(name, "strategy"):
                self.strategy.set_state(copy.deepcopy(dict(data)), arrays)
            for key, value in params.get("policy", {}).items():
                if not np.allclose(getattr(self.policy, key), value, rtol=1e-9, atol=1e-12):
                    raise ValueError(
                        f"{name}: policy.{key}: {type(self.strategy).__name__} derives its policy from its "
                        "state; set its 'strategy' entries instead"
                    )
        except ValueError:
            self.strategy.set_state(old_data, current["strategy"])  # leave the model as it was
            raise

    def _parameter_names(self) -> list[str]:
        return [f"{group}.{key}" for group, entries in self.get_parameters().items() for key in entries]

    def set_random_seed(self, seed: int | None = None) -> None:
        """SB3's ``set_random_seed``: re-seed the strategy, ``predict``'s sampling, the env and its space.

        ``None`` does nothing, as in SB3. From here on, two models re-seeded alike draw alike.
        """
        if seed is None:
            return
        self.seed = _check_int(seed, "seed", 0)
        rng = getattr(self.strategy, "_rng", None)
        if isinstance(rng, np.random.Generator):  # seeded in place: pycma's sampler holds this generator
            rng.bit_generator.state = np.random.default_rng(self.seed).bit_generator.state
        self._predict_rng = np.random.default_rng([self.seed, 0x5EED])
        if self.action_space is not None:
            self.action_space.seed(self.seed)
        if self.env is not None:
            self._seed_env(self.seed)


def _as_scalar(value: Any) -> float:
    """A logged number: per-cluster multipliers (arrays) are logged as their sum, e.g. nu = Σ nu_i."""
    if isinstance(value, (float, int)):  # the common cases, without numpy's dispatch cost
        return float(value)
    if isinstance(value, np.ndarray):
        return float(value.sum())
    return float(np.sum(value)) if np.ndim(value) else float(value)


def _split_info(info: Mapping[str, Any], n: int) -> list[dict[str, Any]]:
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


# ---------------------------------------------------------------------------------------------- thin classes
class REPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="reps"`` (paper eq. 2–3, with sample reuse)."""

    _fixed_strategy = "reps"

    def __init__(self, env: GymLike | None, n_rollouts: int = 100, **kwargs: Any) -> None:
        _reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


class NDREPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="ndreps"``: DREPS with repulsive clusters only."""

    _fixed_strategy = "ndreps"

    def __init__(self, env: GymLike | None, n_rollouts: int = 100, **kwargs: Any) -> None:
        _reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


#: The paper's second name for nDREPS.
NREPS = NDREPS


class DREPS(EpisodicTrainer):
    """:class:`EpisodicTrainer` with ``strategy="dreps"``: repulsive and attractive clusters."""

    _fixed_strategy = "dreps"

    def __init__(self, env: GymLike | None, n_rollouts: int = 100, **kwargs: Any) -> None:
        _reject_strategy_kwarg(type(self).__name__, kwargs)
        super().__init__(env, n_rollouts=n_rollouts, **kwargs)


def _reject_strategy_kwarg(cls_name: str, kwargs: Mapping[str, Any]) -> None:
    if "strategy" in kwargs:
        raise ValueError(f"{cls_name} fixes the strategy; use EpisodicTrainer(env, strategy=...) instead")
