"""SB3 agents (PPO, SAC, TD3, A2C) and sb3-contrib's ARS as baselines on the same envs and rollout budget.

Each SB3 step is one rollout, so an agent with a budget of ``n_rollouts × updates`` timesteps sees exactly
as many rollouts as REPS or DREPS. After every ``n_rollouts`` timesteps the agent's deterministic action
(its "policy mean") is evaluated once, giving a learning curve on the same axis as ours.

ARS (Mania, Guy & Recht 2018; ``sb3_contrib.ARS``) is a parameter-space method itself, so it does not act on
the episodic env: on an :class:`envs.wrappers.EpisodicWrapper` id it trains a linear policy on the
*underlying* step-based env (observations normalised by ``VecNormalize``, the paper's V2), one update at a
time, with the same budget counted in episodes. After each block of ``n_rollouts`` training episodes its
deterministic policy is scored on the wrapper's episode seeds (:meth:`EpisodicWrapper.evaluate_controller`);
point 0 is its zero initial policy, the same policy as θ = 0 of the wrapper's linear policy.

Importing this module registers the agent names in :data:`trainers.experiments.config.EXTRA_STRATEGIES`,
so configs may list them under ``strategies`` with any keyword the SB3 class accepts. It imports SB3 (and
torch) only when an agent is built or given parameters to check, so validating a config stays light.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

import dreps_gym  # noqa: F401  (registers the env ids, also in fresh worker processes)
from envs.evaluation import evaluate_controller
from trainers.experiments.config import EXTRA_STRATEGIES, ConfigError, check_signature

#: Agent name -> class name in ``stable_baselines3`` (or ``sb3_contrib`` for :data:`CONTRIB_AGENTS`).
SB3_AGENTS: dict[str, str] = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "a2c": "A2C", "ars": "ARS"}
CONTRIB_AGENTS = frozenset({"ars"})
#: ARS' most perturbation directions per update by default (sb3-contrib's default n_delta).
ARS_MAX_DELTA = 8
Curve = list[tuple[int, float]]
#: Keys an agent accepts beyond its class's signature, with their defaults. ARS'
#: ``normalize_observations``: True = the ARS paper's V2 (VecNormalize on observations), False = V1.
EXTRA_AGENT_PARAMS: dict[str, dict[str, Any]] = {"ars": {"normalize_observations": True}}


def agent_class(name: str) -> type:
    """The algorithm class of an agent name (imports stable-baselines3, or sb3-contrib for ARS)."""
    if name in CONTRIB_AGENTS:
        try:
            import sb3_contrib
        except ImportError as err:
            raise ImportError(f"agent {name!r} needs sb3-contrib: pip install 'dreps-gym[ars]'") from err
        return getattr(sb3_contrib, SB3_AGENTS[name])
    import stable_baselines3

    return getattr(stable_baselines3, SB3_AGENTS[name])


def largest_divisor(n: int, at_most: int) -> int:
    """The largest divisor of ``n`` that is ``<= at_most`` (1 if none larger)."""
    return max(d for d in range(1, max(1, min(n, at_most)) + 1) if n % d == 0)


def agent_defaults(name: str, n_rollouts: int) -> dict[str, Any]:
    """Settings that suit one-step episodes: on-policy agents update once per ``n_rollouts`` rollouts.

    ``gamma`` has no effect on one-step episodes; off-policy agents keep SB3's defaults but start
    learning after one batch.
    """
    if name == "ppo":
        # a mini-batch size dividing the rollout buffer: SB3 warns about a truncated last mini-batch otherwise
        batch = largest_divisor(n_rollouts, max(2, n_rollouts // 4))
        return {"n_steps": n_rollouts, "batch_size": batch if batch > 1 else n_rollouts, "n_epochs": 10}
    if name == "ars":
        # 2 n_delta episodes per update; dividing n_rollouts puts a curve point exactly at every block
        n_delta = largest_divisor(n_rollouts // 2, ARS_MAX_DELTA) if n_rollouts >= 2 else 1
        return {"n_delta": n_delta, "policy_kwargs": {"with_bias": True}}
    if name == "a2c":
        return {"n_steps": max(1, min(n_rollouts, 20))}
    return {"learning_starts": n_rollouts}


def check_agent_params(name: str, params: Mapping[str, Any]) -> None:
    """Raise ``ConfigError`` naming a key the SB3 class does not take or whose type differs from its
    default (``n_steps: abc``); :data:`EXTRA_AGENT_PARAMS` are accepted beside the signature."""
    for fixed in sorted({"policy", "env"} & set(params)):
        raise ConfigError(f"{fixed}: set by the runner, not by the config")
    extra = EXTRA_AGENT_PARAMS.get(name, {})
    own = {key: value for key, value in params.items() if key not in extra}
    if own:
        check_signature(agent_class(name), own, "")


def policy_mean_curve(eval_env: gym.Env, every: int, evaluation: Mapping[str, int] | None = None) -> Any:
    """An SB3 callback that evaluates the agent's deterministic action once every ``every`` timesteps.

    On a step env behind the episodic wrapper (``evaluation`` given) the action, a θ of the training
    env's wrapper, is also scored as every method's policy mean is (:mod:`envs.evaluation`): every
    ``evaluation["every"]`` rollouts over ``evaluation["n_episodes"]`` episodes, with the training env's
    observation normaliser frozen.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from envs.evaluation import evaluate_theta

    class PolicyMeanCurve(BaseCallback):
        """Every ``every`` timesteps (and at the start), one rollout of the deterministic action."""

        def __init__(self) -> None:
            super().__init__()
            self.eval_env, self.every = eval_env, every
            self.curve: list[tuple[int, float]] = []
            #: Underlying env steps so far at each curve point (``info["env_steps"]``, else 1 per step).
            self.env_steps: list[int] = []
            #: rollouts -> (mean, sd, episodes) of each score (step envs only)
            self.evaluations: dict[int, tuple[float, float, int]] = {}
            self._steps = 0
            self._observation, _ = eval_env.reset(seed=0)

        def _action(self) -> np.ndarray:
            action, _ = self.model.predict(self._observation, deterministic=True)
            return np.asarray(action, dtype=np.float64)

        def _record(self) -> None:
            _, reward, _, _, _ = self.eval_env.step(self._action())
            self.curve.append((self.num_timesteps, float(reward)))
            self.env_steps.append(self._steps)
            last = max(self.evaluations, default=-(10**18))
            if evaluation is not None and self.num_timesteps - last >= evaluation["every"]:
                self.score(evaluation["n_episodes"])

        def score(self, n_episodes: int) -> None:
            """Score the deterministic action over ``n_episodes`` evaluation episodes."""
            wrapper = self.model.get_env().envs[0].unwrapped  # the training env: its normaliser
            result = evaluate_theta(wrapper, self._action(), n_episodes, self.model.seed)
            self.evaluations[int(self.num_timesteps)] = (result.mean, result.std, result.n_episodes)

        def _on_training_start(self) -> None:
            self._record()  # the initial policy, at 0 rollouts, as for the REPS family

        def _on_step(self) -> bool:
            self._steps += sum(int(info.get("env_steps", 1)) for info in self.locals.get("infos", [{}]))
            if self.num_timesteps % self.every == 0:
                self._record()
            return True

        def _on_training_end(self) -> None:
            if evaluation is not None and evaluation["final_episodes"]:
                self.score(evaluation["final_episodes"])

    return PolicyMeanCurve()


def train_agent(
    name: str,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    n_rollouts: int,
    updates: int,
    seed: int,
    tensorboard_log: str | None,
    params: Mapping[str, Any],
    save_path: str | Path | None = None,
    callback: Any = None,
    with_env_steps: bool = False,
    evaluation: Mapping[str, int] | None = None,
    record: AgentRecord | None = None,
) -> Curve | list[tuple[int, float, int]]:
    """Train one SB3 agent for ``n_rollouts × updates`` rollouts; return ``[(rollouts, reward of mean)]``.

    With ``save_path`` the trained agent is also saved there (SB3's own zip; reload with ``PPO.load``).
    ``callback`` (an SB3 callback or a list of them) runs beside the curve recorder (not for ARS on a
    wrapped id, which is stepped one update at a time). With ``with_env_steps`` each point is
    ``(rollouts, reward, underlying env steps so far)``. On a step env behind the episodic wrapper,
    ``evaluation`` (a config's ``evaluation`` plan) scores the policy as :mod:`envs.evaluation` says and
    the scores go into ``record`` (with ARS' wall time per curve point, which no callback sees).
    """
    check_agent_params(name, params)
    wrapped = _episodic_wrapper(env_id, env_kwargs)
    evaluation = evaluation if wrapped else None
    if name == "ars" and wrapped:
        job = AgentJob(
            env_id, env_kwargs, n_rollouts, updates, seed, tensorboard_log, params, save_path, evaluation
        )
        curve, steps, seconds, evaluations = train_ars(job)
        if record is not None:
            record.scores.update(evaluations)
            record.seconds[:] = seconds
        return [(*point, s) for point, s in zip(curve, steps, strict=True)] if with_env_steps else curve
    params = {key: value for key, value in params.items() if key not in EXTRA_AGENT_PARAMS.get(name, {})}
    env = gym.make(env_id, **env_kwargs)
    eval_env = gym.make(env_id, **env_kwargs)
    try:
        model = agent_class(name)(
            "LinearPolicy" if name == "ars" else "MlpPolicy",
            env,
            seed=seed,
            tensorboard_log=tensorboard_log,
            verbose=0,
            device="cpu",
            **{**agent_defaults(name, n_rollouts), **params},
        )
        recorder = policy_mean_curve(eval_env, n_rollouts, evaluation)
        extra = callback if isinstance(callback, list) else [] if callback is None else [callback]
        model.learn(n_rollouts * updates, callback=[recorder, *extra], tb_log_name=f"{name}_seed{seed}")
        if record is not None:
            record.scores.update(recorder.evaluations)
        if save_path is not None:
            model.save(save_path)
        if with_env_steps:
            return [(*point, s) for point, s in zip(recorder.curve, recorder.env_steps, strict=True)]
        return recorder.curve
    finally:
        env.close()
        eval_env.close()


def _episodic_wrapper(env_id: str, env_kwargs: Mapping[str, Any]) -> bool:
    """True if the id makes an :class:`envs.wrappers.EpisodicWrapper` (ARS then trains on its inner env)."""
    from envs.wrappers import EpisodicWrapper

    env = gym.make(env_id, **env_kwargs)
    try:
        return isinstance(env.unwrapped, EpisodicWrapper)
    finally:
        env.close()


class AgentJob(NamedTuple):
    """One baseline training run: env, budget (``n_rollouts × updates`` episodes), seed and outputs."""

    env_id: str
    env_kwargs: Mapping[str, Any]
    n_rollouts: int
    updates: int
    seed: int
    tensorboard_log: str | None
    params: Mapping[str, Any]
    save_path: str | Path | None = None
    evaluation: Mapping[str, int] | None = None  # a config's evaluation plan (None: no scores)


Scores = dict[int, tuple[float, float, int]]


@dataclass
class AgentRecord:
    """What a baseline run reports beside its curve: its scores (rollouts -> (mean, sd, episodes)) and,
    for ARS, the seconds since the start at each curve point."""

    scores: Scores = field(default_factory=dict)
    seconds: list[float] = field(default_factory=list)


def train_ars(job: AgentJob) -> tuple[Curve, list[int], list[float], Scores]:
    """ARS on the step-based env inside an episodic wrapper id, for ``n_rollouts × updates`` episodes.

    Returns the curve ``[(training episodes, return of the deterministic policy on one episode)]``, the
    training env steps and the seconds since the start (scoring included) at each point, and the scores
    of the evaluation plan (training episodes -> (mean, sd, episodes); :mod:`envs.evaluation`, the same
    seeds and unshaped return as every other method). ARS is stepped one update at a time (``learn``
    with ``reset_num_timesteps=False``) because its own loop counts env steps, not episodes.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.utils import configure_logger
    from stable_baselines3.common.vec_env import VecNormalize

    env_id, env_kwargs, n_rollouts, updates, seed, tensorboard_log, params, save_path, plan = job
    params = {**EXTRA_AGENT_PARAMS["ars"], **params}
    normalize = bool(params.pop("normalize_observations"))
    scorer = gym.make(env_id, **env_kwargs).unwrapped
    scorer.reset(seed=seed)
    spec = scorer.inner_spec
    venv = VecNormalize(
        make_vec_env(lambda: gym.make(spec), n_envs=1, seed=seed),
        training=normalize,
        norm_obs=normalize,
        norm_reward=False,
        gamma=1.0,
    )
    try:
        model = agent_class("ars")(
            "LinearPolicy",
            venv,
            seed=seed,
            verbose=0,
            device="cpu",
            **{**agent_defaults("ars", n_rollouts), **params},
        )
        model.set_logger(configure_logger(0, tensorboard_log, f"ars_seed{seed}"))
        per_update = model.pop_size * model.n_eval_episodes
        budget = n_rollouts * updates

        def act(obs: np.ndarray, t: int) -> np.ndarray:
            return _ars_action(model, venv, obs)

        def score() -> float:
            return scorer.evaluate_controller(act)[0]

        def fast(obs: np.ndarray, t: int) -> np.ndarray:
            return linear(venv.normalize_obs(np.asarray(obs, dtype=np.float32)))

        scores: Scores = {}
        linear: Callable[[np.ndarray], np.ndarray] | None = None

        def evaluate(episodes: int, n_episodes: int) -> None:
            if plan is not None and n_episodes:
                nonlocal linear
                linear = ars_linear_controller(model)
                result = evaluate_controller(scorer, fast if linear is not None else act, n_episodes, seed)
                scores[episodes] = (result.mean, result.std, result.n_episodes)

        started = time.perf_counter()
        curve, steps, episodes = [(0, score())], [0], 0
        evaluate(0, plan["n_episodes"] if plan else 0)
        seconds = [time.perf_counter() - started]
        while episodes < budget:
            model.learn(1, reset_num_timesteps=episodes == 0, log_interval=1)
            episodes += per_update
            if episodes >= len(curve) * n_rollouts or episodes >= budget:
                curve.append((episodes, score()))
                steps.append(int(model.num_timesteps))
                if plan is not None and episodes < budget and episodes - max(scores) >= plan["every"]:
                    evaluate(episodes, plan["n_episodes"])
                seconds.append(time.perf_counter() - started)
        evaluate(episodes, plan["final_episodes"] if plan else 0)
        if save_path is not None:
            model.save(save_path)
            rms = venv.obs_rms  # as plain arrays: model files are data, never pickles (unused when V1)
            np.savez(Path(save_path).with_suffix(".obs_rms.npz"), mean=rms.mean, var=rms.var, count=rms.count)
        return curve, steps, seconds, scores
    finally:
        venv.close()
        scorer.close()


def ars_linear_controller(model: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """ARS' linear policy as a numpy map ``clip(W·obs + b)`` (None for any other network).

    ``model.predict`` costs about 100 µs a step in torch, several times a MuJoCo step: scoring over 100
    episodes of 1,000 steps would cost more than ARS' training. The map is the policy's own weights,
    read at the moment of scoring, and agrees with ``predict`` to float32 rounding (tested).
    """
    layers = list(getattr(model.policy, "action_net", ()))
    if len(layers) != 1 or getattr(model.policy, "squash_output", True):
        return None
    weight = layers[0].weight.detach().cpu().numpy().astype(np.float64)
    bias = layers[0].bias.detach().cpu().numpy().astype(np.float64) if layers[0].bias is not None else 0.0
    low, high = model.action_space.low.astype(np.float64), model.action_space.high.astype(np.float64)
    return lambda obs: np.clip(weight @ np.asarray(obs, dtype=np.float64) + bias, low, high)


def _ars_action(model: Any, venv: Any, obs: np.ndarray) -> np.ndarray:
    """The ARS agent's deterministic action on a raw observation (normalised with its frozen statistics)."""
    action, _ = model.predict(venv.normalize_obs(np.asarray(obs, dtype=np.float32)), deterministic=True)
    return np.asarray(action, dtype=np.float64)


for _name in SB3_AGENTS:
    EXTRA_STRATEGIES[_name] = lambda params, _n=_name: check_agent_params(_n, params)
