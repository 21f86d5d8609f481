"""A one-dimensional env whose action picks a fault, for the tests of the rollout workers.

``>= 1`` exits the process (code 3: a crash inside an env's C code), ``[0.5, 1)`` sleeps for ever (a hung
simulator), ``<= -1`` raises, ``(-1, -0.5]`` returns a NaN reward; any other action is an ordinary step
with reward 0. With the ``rbf`` policy and a constant θ = c the action is c at every step.
"""

from __future__ import annotations

import math
import os
import time

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class FaultyEnv(gym.Env[np.ndarray, np.ndarray]):
    """See the module doc."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
    action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(1), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = float(np.asarray(action).reshape(-1)[0])
        if a >= 1.0:
            os._exit(3)
        while a >= 0.5:
            time.sleep(60)
        if a <= -1.0:
            raise RuntimeError("the env broke")
        return np.zeros(1), (math.nan if a <= -0.5 else 0.0), False, False, {}


class FaultyBatchEnv(FaultyEnv):
    """The same faults on the batched path of a project task (one call per chunk of θ)."""

    supports_batch = True

    def evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, dict]:
        return np.array([self.step(theta)[1] for theta in thetas]), {}


def register(env_id: str) -> str:
    """Register :class:`FaultyEnv` as ``env_id`` (5 steps per episode) once; returns the id."""
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=FaultyEnv, max_episode_steps=5)
    return env_id
