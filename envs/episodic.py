"""The parameter-space episodic interface shared by every dreps-gym task.

Policy search in parameter space treats a whole rollout as one decision: the agent picks a parameter
vector θ, the task runs it to the end and returns one reward. Expressing that as a Gymnasium env lets
the same registered ids serve REPS-family trainers, CMA-ES and SB3 agents alike: one ``step`` is one
rollout, every episode lasts exactly one step, and the observation is a constant context.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError

from dreps_gym.validation import check_count

BatchInfo = dict[str, np.ndarray]


class EpisodicEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base class: one step = one rollout of the parameter vector given as the action.

    Subclasses set ``self.action_space`` (a finite ``Box``) in ``__init__`` and implement
    :meth:`_evaluate_batch`, which maps an ``(n, D)`` array of parameter vectors (already checked and
    clipped to the action space) to ``(rewards (n,), info)`` where ``info`` maps names to arrays whose
    first axis has length ``n``. ``step`` and :meth:`evaluate_batch` are both built on it, so the
    single-rollout and the batched paths can never disagree.

    Observation: a constant context ``np.zeros(1, dtype=float32)`` (these tasks are context-free).

    Empty batches: ``evaluate_batch`` of a ``(0, D)`` array returns rewards of shape ``(0,)`` and the same
    info keys as any other batch, each an empty array of the usual dtype and trailing shape. It runs no
    rollout for the caller (one probe rollout per env, done once and undone, finds the info's layout)
    and leaves what ``render`` shows unchanged.

    Closing: after ``close()`` every use (``reset``, ``step``, ``evaluate_batch``, ``render``,
    ``render_trajectory``) raises ``gymnasium.error.ClosedEnvironmentError``; nothing is reopened.
    ``close()`` itself may be called any number of times.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}

    #: The environment evaluates many parameter vectors at once; trainers use it for speed.
    supports_batch: bool = True

    def __init__(self, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.observation_space = spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float32)
        self._context = np.zeros(1, dtype=np.float32)
        self._last_batch: np.ndarray | None = None
        self._last_rewards: np.ndarray | None = None
        self._empty_info: BatchInfo | None = None
        self._closed = False

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self.ensure_open("reset")
        super().reset(seed=seed)
        return self._context.copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.ensure_open("step")
        rewards, info = self.evaluate_batch(np.asarray(action, dtype=np.float64)[None, ...])
        step_info = {key: _scalar_or_array(value[0]) for key, value in info.items()}
        return self._context.copy(), float(rewards[0]), True, False, step_info

    # ------------------------------------------------------------------ batched path
    @property
    def param_dim(self) -> int:
        """Number of policy parameters D (the action's length)."""
        return int(np.prod(self.action_space.shape))

    def evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        """Run one rollout per row of ``thetas`` (shape ``(n, D)``) and return ``(rewards, info)``.

        Rows are checked (finite, right length) and clipped to the action space; ``info["clipped"]``
        says which rows were. Raises ``ValueError`` on bad input instead of returning garbage.
        """
        self.ensure_open("evaluate_batch")
        thetas = self.check_actions(thetas)
        if len(thetas) == 0:
            return np.zeros(0), self._empty_batch_info()
        clipped = np.clip(thetas, self.action_space.low, self.action_space.high)
        was_clipped = np.any(clipped != thetas, axis=1)
        rewards, info = self._evaluate_batch(clipped)
        rewards = np.asarray(rewards, dtype=np.float64)
        if rewards.shape != (thetas.shape[0],):
            raise RuntimeError(
                f"{type(self).__name__}._evaluate_batch returned rewards of shape {rewards.shape}"
            )
        self._last_batch, self._last_rewards = clipped, rewards
        return rewards, {**info, "clipped": was_clipped}

    def _empty_batch_info(self) -> BatchInfo:
        """The info of an empty batch: every key of a real batch's info, as a length-0 array.

        Its layout comes from one probe rollout of the action box's centre; the attributes that rollout
        changed (what ``render`` shows) are put back, so the probe is invisible.
        """
        if getattr(self, "_empty_info", None) is None:
            saved = dict(vars(self))
            centre = 0.5 * (self.action_space.low + self.action_space.high).astype(np.float64)
            try:
                _, info = self._evaluate_batch(centre[None, :])
            finally:
                vars(self).update(saved)
            info = {**info, "clipped": np.zeros(1, dtype=bool)}
            self._empty_info = {key: np.asarray(value)[:0] for key, value in info.items()}
        return {key: value.copy() for key, value in self._empty_info.items()}

    def check_actions(self, thetas: np.ndarray) -> np.ndarray:
        """Return ``thetas`` as a float64 ``(n, D)`` array or raise ``ValueError`` naming the problem."""
        try:
            arr = np.asarray(thetas, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be an array of numbers, got {type(thetas).__name__}") from err
        dim = self.param_dim
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != dim:
            raise ValueError(f"action must have shape ({dim},) or (n, {dim}), got {np.shape(thetas)}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("action contains NaN or inf")
        return arr

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        raise NotImplementedError

    # ------------------------------------------------------------------ life cycle
    def ensure_open(self, action: str) -> None:
        """Raise ``ClosedEnvironmentError`` if the env was closed (``action`` names what was tried)."""
        if getattr(self, "_closed", False):
            raise ClosedEnvironmentError(f"{type(self).__name__}.{action}() called after close()")

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has been called."""
        return getattr(self, "_closed", False)

    def attach(self, resource: Any) -> None:
        """Close ``resource`` (anything with ``close()``) when this env closes: workers that evaluate its
        batches elsewhere (Ray actors) live exactly as long as the env they serve."""
        if not hasattr(self, "_attached"):
            self._attached: list[Any] = []
        self._attached.append(resource)

    def close(self) -> None:
        """Free what the env holds; afterwards every use raises (see the class docstring)."""
        self._closed = True
        for resource in getattr(self, "_attached", ()):
            resource.close()
        self._attached = []
        super().close()

    # ------------------------------------------------------------------ rendering support
    def render_trajectory(
        self, theta: np.ndarray, n_frames: int = 40, width: int = 160, height: int = 120
    ) -> list[np.ndarray]:
        """``n_frames`` RGB frames ``(height, width, 3)`` uint8 along the motion of one parameter vector
        ``theta`` (checked and clipped like an action), evenly spaced in time — for tasks with a motion to
        watch (the WAM tasks); ``render()`` shows only the end of a rollout. Needs no ``render_mode``."""
        self.ensure_open("render_trajectory")
        n_frames = check_count(n_frames, "n_frames", 2, 1000)
        width = check_count(width, "width", 16, 2048)
        height = check_count(height, "height", 16, 2048)
        thetas = self.check_actions(theta)
        if len(thetas) != 1:
            raise ValueError(f"theta must be one parameter vector, got {len(thetas)}")
        clipped = np.clip(thetas, self.action_space.low, self.action_space.high)
        return self._render_trajectory(clipped, n_frames, width, height)

    def _render_trajectory(
        self, theta: np.ndarray, n_frames: int, width: int, height: int
    ) -> list[np.ndarray]:
        raise NotImplementedError(f"{type(self).__name__} has no motion to render")

    def set_render_policy(
        self,
        mean: np.ndarray,
        cov: np.ndarray,
        clusters_low: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        clusters_high: Sequence[tuple[np.ndarray, np.ndarray]] = (),
    ) -> None:
        """Tell the renderer which Gaussian policy to draw and, optionally, the last update's repulsive
        (``clusters_low``) and attractive (``clusters_high``) clusters as ``(mean, cov)`` pairs — the
        ``info["clusters_low"]``/``info["clusters_high"]`` of a DREPS ``tell``. Trainers call this."""
        self._render_policy = (np.asarray(mean, dtype=np.float64), np.asarray(cov, dtype=np.float64))
        self._render_clusters = tuple(
            [(np.asarray(m, dtype=np.float64), np.asarray(c, dtype=np.float64)) for m, c in group]
            for group in (clusters_low, clusters_high)
        )

    def render_clusters(
        self,
    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[np.ndarray, np.ndarray]]]:
        """The (low, high) clusters set by :meth:`set_render_policy` (empty lists if none)."""
        return getattr(self, "_render_clusters", ([], []))

    def render_policy(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The policy set by :meth:`set_render_policy`, else the Gaussian of the last batch, else None."""
        policy = getattr(self, "_render_policy", None)
        if policy is not None:
            return policy
        if self._last_batch is not None and len(self._last_batch) > 1:
            return self._last_batch.mean(axis=0), np.cov(self._last_batch, rowvar=False).reshape(
                self.param_dim, self.param_dim
            )
        return None


def _scalar_or_array(value: Any) -> Any:
    """Unwrap 0-d numpy values to Python scalars so ``step`` infos look like ordinary Gymnasium infos."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    if isinstance(value, np.generic):
        return value.item()
    return value
