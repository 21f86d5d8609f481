"""SB3 agents (PPO, SAC, TD3, A2C) as baselines on the same one-step episodic envs and rollout budget.

Each SB3 step is one rollout, so an agent with a budget of ``n_rollouts × updates`` timesteps sees exactly
as many rollouts as REPS or DREPS. After every ``n_rollouts`` timesteps the agent's deterministic action
(its "policy mean") is evaluated once, giving a learning curve on the same axis as ours.

Importing this module registers the agent names in :data:`trainers.config.EXTRA_STRATEGIES`, so configs
may list them under ``strategies`` with any keyword the SB3 class accepts. It imports SB3 (and torch) only
when an agent is built or given parameters to check, so validating a config stays light.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import dreps_gym  # noqa: F401  (registers the env ids, also in fresh worker processes)
from trainers.config import EXTRA_STRATEGIES, ConfigError, check_signature

#: Agent name -> class name in ``stable_baselines3``.
SB3_AGENTS: dict[str, str] = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "a2c": "A2C"}


def agent_class(name: str) -> type:
    """The SB3 algorithm class of an agent name (imports stable-baselines3)."""
    import stable_baselines3

    return getattr(stable_baselines3, SB3_AGENTS[name])


def agent_defaults(name: str, n_rollouts: int) -> dict[str, Any]:
    """Settings that suit one-step episodes: on-policy agents update once per ``n_rollouts`` rollouts.

    ``gamma`` has no effect on one-step episodes; off-policy agents keep SB3's defaults but start
    learning after one batch.
    """
    if name == "ppo":
        return {"n_steps": n_rollouts, "batch_size": max(2, n_rollouts // 4), "n_epochs": 10}
    if name == "a2c":
        return {"n_steps": max(1, min(n_rollouts, 20))}
    return {"learning_starts": n_rollouts}


def check_agent_params(name: str, params: Mapping[str, Any]) -> None:
    """Raise ``ConfigError`` naming a key the SB3 class does not take or whose type differs from its
    default (``n_steps: abc``)."""
    for fixed in sorted({"policy", "env"} & set(params)):
        raise ConfigError(f"{fixed}: set by the runner, not by the config")
    if params:
        check_signature(agent_class(name), params, "")


def policy_mean_curve(eval_env: gym.Env, every: int) -> Any:
    """An SB3 callback that evaluates the agent's deterministic action once every ``every`` timesteps."""
    from stable_baselines3.common.callbacks import BaseCallback

    class PolicyMeanCurve(BaseCallback):
        """Every ``every`` timesteps (and at the start), one rollout of the deterministic action."""

        def __init__(self) -> None:
            super().__init__()
            self.eval_env, self.every = eval_env, every
            self.curve: list[tuple[int, float]] = []
            self._observation, _ = eval_env.reset(seed=0)

        def _record(self) -> None:
            action, _ = self.model.predict(self._observation, deterministic=True)
            _, reward, _, _, _ = self.eval_env.step(np.asarray(action, dtype=np.float64))
            self.curve.append((self.num_timesteps, float(reward)))

        def _on_training_start(self) -> None:
            self._record()  # the initial policy, at 0 rollouts, as for the REPS family

        def _on_step(self) -> bool:
            if self.num_timesteps % self.every == 0:
                self._record()
            return True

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
) -> list[tuple[int, float]]:
    """Train one SB3 agent for ``n_rollouts × updates`` rollouts; return ``[(rollouts, reward of mean)]``.

    With ``save_path`` the trained agent is also saved there (SB3's own zip; reload with ``PPO.load``).
    ``callback`` (an SB3 callback or a list of them) runs beside the curve recorder.
    """
    check_agent_params(name, params)
    env = gym.make(env_id, **env_kwargs)
    eval_env = gym.make(env_id, **env_kwargs)
    try:
        model = agent_class(name)(
            "MlpPolicy",
            env,
            seed=seed,
            tensorboard_log=tensorboard_log,
            verbose=0,
            device="cpu",
            **{**agent_defaults(name, n_rollouts), **params},
        )
        recorder = policy_mean_curve(eval_env, n_rollouts)
        extra = callback if isinstance(callback, list) else [] if callback is None else [callback]
        model.learn(n_rollouts * updates, callback=[recorder, *extra], tb_log_name=f"{name}_seed{seed}")
        if save_path is not None:
            model.save(save_path)
        return recorder.curve
    finally:
        env.close()
        eval_env.close()


for _name in SB3_AGENTS:
    EXTRA_STRATEGIES[_name] = lambda params, _n=_name: check_agent_params(_n, params)
