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
    register_wrapped_envs()


#: Step-based Gymnasium tasks as parameter-space episodic envs (:mod:`envs.wrappers`): the generic id takes
#: ``env_id=`` and the wrapper's options; the named ids fix the task and a linear policy.
WRAPPED_TASKS: dict[str, str] = {
    "Pendulum-v1": "dreps_gym/Pendulum-linear-v0",
    "MountainCarContinuous-v0": "dreps_gym/MountainCarContinuous-linear-v0",
    "Swimmer-v5": "dreps_gym/Swimmer-linear-v0",  # these three need the mujoco extra
    "Hopper-v5": "dreps_gym/Hopper-linear-v0",
    "HalfCheetah-v5": "dreps_gym/HalfCheetah-linear-v0",
}


def register_wrapped_envs() -> None:
    """Register ``dreps_gym/Episodic-v0`` and one linear-policy id per task of :data:`WRAPPED_TASKS`."""
    if "dreps_gym/Episodic-v0" not in gym.registry:
        gym.register(id="dreps_gym/Episodic-v0", entry_point="envs.wrappers:make_episodic")
    for task, env_id in WRAPPED_TASKS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="envs.wrappers:make_episodic",
                kwargs={"env_id": task, "policy": "linear"},
            )


def suggest_id(env_id: str) -> str | None:
    """The registered id ``env_id`` most likely means (a misspelling, another case, a missing namespace)."""
    import difflib

    register_envs()
    known = list(gym.registry)
    by_name = {key.split("/")[-1].lower(): key for key in known}
    name = env_id.split(":")[-1].split("/")[-1].lower()
    if name in by_name:
        return by_name[name]
    close = difflib.get_close_matches(env_id.split(":")[-1], known, n=1, cutoff=0.75)
    if close:
        return close[0]
    near = difflib.get_close_matches(name, list(by_name), n=1, cutoff=0.75)
    return by_name[near[0]] if near else None


def check_env_id(env_id: str, name: str = "env") -> str:
    """``env_id`` if Gymnasium knows it, else a ``ValueError`` naming ``name`` with a "did you mean".

    ``module:id`` ids are imported only when made (the module registers them), so they pass.
    """
    register_envs()
    if ":" in env_id or env_id in gym.registry:
        return env_id
    guess = suggest_id(env_id)
    hint = f"; did you mean {guess!r}?" if guess else " (list them with gymnasium.pprint_registry())"
    raise ValueError(f"{name}: {env_id!r} is not a registered Gymnasium id{hint}")
