"""Watch a policy of a wrapped Gymnasium env: one episode of θ, rendered through the env's ``rgb_array``.

Training never renders (it would cost more than the physics), so the episodic wrapper keeps a plain inner
env. To see what a θ does, :func:`record_episode` makes a second copy of the underlying env with
``render_mode="rgb_array"`` and runs one episode with the same controller, the same frozen observation
normalisation and the same episode-seed convention as training (``inner.reset(seed=seed)``), so the
return it reports is the return training would see for that seed.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from envs.wrappers import EpisodicWrapper, policy_controller


@dataclass
class EpisodeRecording:
    """Undiscounted return, number of steps and (if rendered) the frames of one episode."""

    episode_return: float
    length: int
    frames: list[np.ndarray] = field(default_factory=list)


def headless_rendering() -> None:
    """Pick MuJoCo's EGL backend when no display is there (its default, GLFW, needs one); a value the
    user set is kept."""
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("MUJOCO_GL", "egl")


def record_episode(
    env: EpisodicWrapper,
    theta: np.ndarray,
    seed: int,
    render: bool = True,
    size: tuple[int, int] | None = None,
    frames_at: Collection[int] | None = None,
) -> EpisodeRecording:
    """Run ``θ`` for one episode from ``reset(seed=seed)``; with ``render``, one frame per state.

    :param env: the episodic wrapper whose policy, normaliser and episode cap are used (unchanged).
    :param size: ``(width, height)`` asked of envs that take ``width``/``height`` (MuJoCo); others
        render at their own size.
    :param frames_at: render only these states (0 = the reset state, k = after step k); drawing a frame
        costs far more than a physics step, so a film of 100 frames of a 1,000-step episode draws 100.
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape != (env.policy.n_params,) or not np.all(np.isfinite(theta)):
        raise ValueError(f"theta must be {env.policy.n_params} finite numbers, got shape {theta.shape}")
    act = policy_controller(env.policy, theta, env.observation_scale())
    inner = _rendering_copy(env, size) if render else env.inner
    try:
        wanted = (lambda k: True) if frames_at is None else set(frames_at).__contains__
        obs, _ = inner.reset(seed=int(seed))
        frames = [_frame(inner)] if render and wanted(0) else []
        total, steps, done = 0.0, 0, False
        while not done and steps < env.max_steps:
            obs, reward, terminated, truncated, _ = inner.step(act(np.asarray(obs, dtype=np.float64), steps))
            total += float(reward)
            steps += 1
            done = terminated or truncated
            if render and wanted(steps):
                frames.append(_frame(inner))
    finally:
        if render:
            inner.close()
    return EpisodeRecording(total, steps, frames)


def _rendering_copy(env: EpisodicWrapper, size: tuple[int, int] | None) -> gym.Env:
    """A fresh copy of the underlying env that renders ``rgb_array`` frames."""
    spec = env.inner_spec
    if spec is None:
        raise ValueError("recording needs an underlying env made by gym.make (its spec is copied)")
    headless_rendering()
    kwargs: dict[str, Any] = {**spec.kwargs, **env.env_kwargs, "render_mode": "rgb_array"}
    if size is not None:
        try:
            copy = gym.make(spec.id, width=int(size[0]), height=int(size[1]), **kwargs)
            kwargs.update(width=int(size[0]), height=int(size[1]))
        except TypeError:  # the env draws at its own size; the caller resizes
            copy = gym.make(spec.id, **kwargs)
    else:
        copy = gym.make(spec.id, **kwargs)
    if _has_camera(copy, TRACKING_CAMERA) and "camera_name" not in kwargs and "camera_id" not in kwargs:
        copy.close()  # the locomotion tasks walk out of the free camera's view: follow them
        copy = gym.make(spec.id, camera_name=TRACKING_CAMERA, **kwargs)
    return copy


#: The camera Gymnasium's MuJoCo locomotion models define to follow the body (Swimmer, Hopper, ...).
TRACKING_CAMERA = "track"


def _has_camera(env: gym.Env, name: str) -> bool:
    """True if the env is a MuJoCo env whose model has a camera called ``name``."""
    model = getattr(env.unwrapped, "model", None)
    n_cameras = getattr(model, "ncam", 0)
    return any(model.camera(k).name == name for k in range(n_cameras)) if n_cameras else False


def _frame(env: gym.Env) -> np.ndarray:
    frame = env.render()
    if not isinstance(frame, np.ndarray) or frame.ndim != 3:
        raise ValueError(f"{env.spec.id if env.spec else env} returned no rgb_array frame: {type(frame)}")
    return np.asarray(frame, dtype=np.uint8)
