"""Gymnasium ids of the dreps-gym tasks, registered when :mod:`dreps_gym` is imported.

Entry points are strings, so registering costs nothing: a task's module (and PyBullet, for the WAM
tasks) is imported only by ``gym.make``.
"""

from __future__ import annotations

import gymnasium as gym

#: id -> entry point. Every episode is one rollout, i.e. one step: ``terminated`` is always True, so no
#: TimeLimit is added (it would also set ``truncated``).
ENV_IDS: dict[str, str] = {
    "dreps_gym/Multimodal2D-v0": "envs.multimodal:MultimodalEnv",
    "dreps_gym/WamBottles-v0": "envs.wam.bottles:WamBottlesEnv",
    "dreps_gym/WamCircle-v0": "envs.wam.circle:WamCircleEnv",
}
#: The spec's ``reward_threshold`` where the task defines success: the 2-D task (default optima) within 5 %
#: of its optimum −10.98; the bottles' S path without a knocked bottle (R > −1, Fig. 10). The circle task
#: has none (the paper compares learning curves).
REWARD_THRESHOLDS: dict[str, float] = {
    "dreps_gym/Multimodal2D-v0": -11.53,
    "dreps_gym/WamBottles-v0": -1.0,
}


def register_envs() -> None:
    """Register every dreps-gym id with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, reward_threshold=REWARD_THRESHOLDS.get(env_id))
