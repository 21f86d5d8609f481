"""Callbacks SB3 does not have; everything else (CheckpointCallback, StopTrainingOnMaxEpisodes, ...) is
SB3's own.

:class:`EvaluationCallback` is SB3's ``EvalCallback`` for parameter-space training on a step env: every
``eval_freq`` rollouts it scores the policy mean over ``n_eval_episodes`` evaluation episodes
(:mod:`envs.evaluation`: fixed seeds training never draws, the observation normaliser frozen) and logs
``eval/mean_return`` and ``eval/std_return``. SB3's own ``EvalCallback`` cannot do this: it steps an eval
env with the agent's actions, and here an action is a whole parameter vector.

:class:`PolicyImageCallback` draws, for 2-D policies, the update's samples (coloured by reward), the
strategy's clusters and the policy, and logs the picture to TensorBoard as ``train/policy_image``. The
trainer adds it by itself when TensorBoard is on (``image_interval`` updates apart); it only reads
``self.locals`` as set at ``on_rollout_end`` (``thetas``, ``rewards``, ``info``), so it never changes a run.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback
from stable_baselines3.common.logger import Image

from dreps_gym.validation import check_count
from envs.evaluation import N_EVAL_EPISODES, Evaluation, evaluate_theta, is_step_task

#: Tag of the 2-D image in TensorBoard (documented in docs/tensorboard.md).
IMAGE_TAG = "train/policy_image"
_GRID = 40


class PolicyImageCallback(BaseCallback):
    """Log an image of samples, clusters and the 2-D policy every ``every`` updates.

    :param every: updates between images (the first update is always drawn).
    :param landscape: shade the reward landscape when the env has a batched path (computed on a deep copy
        of the env, so the training env's state and random numbers are untouched).
    """

    def __init__(self, every: int = 10, landscape: bool = True, verbose: int = 0) -> None:
        super().__init__(verbose)
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.every = every
        self.landscape = landscape
        self._env_copy: Any = None
        self.n_images = 0

    def _init_callback(self) -> None:
        batch_env = getattr(self.model, "_batch_env", None)
        if self.landscape and batch_env is not None:
            try:
                self._env_copy = copy.deepcopy(batch_env.unwrapped)
            except Exception:  # an env that cannot be copied simply gets no landscape
                self._env_copy = None

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        n_updates = int(getattr(self.model, "n_updates", 0))
        if "thetas" not in self.locals or (n_updates - 1) % self.every != 0:
            return
        thetas = np.asarray(self.locals["thetas"])
        if thetas.ndim != 2 or thetas.shape[1] != 2:
            return
        image = self.draw(thetas, np.asarray(self.locals["rewards"]), self.locals.get("info", {}))
        self.logger.record(IMAGE_TAG, Image(image, "HWC"), exclude=("stdout", "log", "json", "csv"))
        self.n_images += 1

    def draw(self, thetas: np.ndarray, rewards: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Render the picture and return it as an ``(H, W, 3)`` uint8 array."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(5, 5), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        policy = self.model.policy
        lo, hi = self._bounds(thetas, policy.mean, policy.cov)
        self._draw_landscape(ax, lo, hi)
        ax.scatter(thetas[:, 0], thetas[:, 1], c=rewards, s=10, cmap="viridis", zorder=3)
        for mean, cov in info.get("clusters_low") or []:
            _ellipse(ax, mean, cov, color="tab:red", style="--")
        for mean, cov in info.get("clusters_high") or []:
            _ellipse(ax, mean, cov, color="tab:green", style="--")
        _ellipse(ax, policy.mean, policy.cov, color="black", style="-")
        ax.plot(*policy.mean, "k+", markersize=12, zorder=4)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
        title = f"update {self.model.n_updates}: samples (yellow = high reward), policy, clusters"
        ax.set_title(title, fontsize=8)
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.07, top=0.93)  # tight_layout costs ~30 ms
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    @staticmethod
    def _bounds(thetas: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        spread = 2.5 * np.sqrt(np.diag(cov))
        lo = np.minimum(thetas.min(axis=0), mean - spread)
        hi = np.maximum(thetas.max(axis=0), mean + spread)
        margin = 0.05 * (hi - lo) + 1e-6
        return lo - margin, hi + margin

    def _draw_landscape(self, ax: Any, lo: np.ndarray, hi: np.ndarray) -> None:
        if self._env_copy is None:
            return
        xs, ys = np.linspace(lo[0], hi[0], _GRID), np.linspace(lo[1], hi[1], _GRID)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        rewards, _ = self._env_copy.evaluate_batch(grid)
        ax.contourf(xs, ys, np.asarray(rewards).reshape(_GRID, _GRID), levels=12, cmap="Greys", alpha=0.5)


def _ellipse(ax: Any, mean: Any, cov: Any, color: str, style: str) -> None:
    """Draw the 1- and 2-sigma contours of N(mean, cov)."""
    mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
    vals, vecs = np.linalg.eigh(cov)
    angle = np.linspace(0.0, 2.0 * np.pi, 64)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    for scale in (1.0, 2.0):
        pts = mean[:, None] + scale * vecs @ (np.sqrt(np.maximum(vals, 0.0))[:, None] * circle)
        ax.plot(pts[0], pts[1], style, color=color, linewidth=1.2, zorder=4)


class RolloutProgressBar(ProgressBarCallback):
    """SB3's progress bar, advanced by one per ``on_step`` (one rollout) instead of by ``num_envs``.

    SB3 calls ``on_step`` once per vectorised step of ``num_envs`` transitions; the trainer calls it once
    per rollout, so SB3's bar would over-count with ``n_envs > 1``. ``learn(progress_bar=True)`` uses this.
    """

    def _on_step(self) -> bool:
        self.pbar.update(1)
        return True


class EvaluationCallback(BaseCallback):
    """Score the trainer's policy mean every ``eval_freq`` rollouts, and at the start of training.

    :param eval_freq: training rollouts between two evaluations (checked after each update, so an
        evaluation falls on the first update boundary at or past each multiple).
    :param n_eval_episodes: evaluation episodes per score.
    :param seed: fixes the evaluation seeds (default: the trainer's seed).

    The scores are kept in :attr:`evaluations` as ``(num_timesteps, Evaluation)``: the policy scored at
    ``num_timesteps`` is the one that draws the next batch. Each is logged as ``eval/mean_return`` and
    ``eval/std_return`` (and ``eval/episodes``, the episodes behind the mean) and dumped at its step, as
    SB3's ``EvalCallback`` does. Evaluation episodes are not timesteps.
    """

    def __init__(
        self,
        eval_freq: int,
        n_eval_episodes: int = N_EVAL_EPISODES,
        seed: int | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.eval_freq = check_count(eval_freq, "eval_freq", 1)
        self.n_eval_episodes = check_count(n_eval_episodes, "n_eval_episodes", 1)
        self.seed = seed
        self.evaluations: list[tuple[int, Evaluation]] = []
        self._wrapper: Any = None

    def _init_callback(self) -> None:
        batch_env = getattr(self.model, "_batch_env", None)
        if batch_env is None or not is_step_task(batch_env):
            raise ValueError(
                "EvaluationCallback scores the policy on a step env behind the episodic wrapper "
                "(gym.make('dreps_gym/Episodic-v0', env_id=...)) trained in this process (n_envs=1)"
            )
        self._wrapper = batch_env.unwrapped
        if self.seed is None:
            self.seed = getattr(self.model, "seed", None)

    def _on_training_start(self) -> None:
        if not self.evaluations or self.evaluations[-1][0] != self.num_timesteps:
            self.evaluate()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        last = self.evaluations[-1][0] if self.evaluations else 0
        if self.num_timesteps - last >= self.eval_freq:
            self.evaluate()

    def evaluate(self, n_episodes: int | None = None) -> Evaluation:
        """Score the current policy mean now (``n_episodes``, default ``n_eval_episodes``); log, keep it."""
        n_episodes = self.n_eval_episodes if n_episodes is None else n_episodes
        theta = np.asarray(self.model.strategy.mean, dtype=np.float64)
        result = evaluate_theta(self._wrapper, theta, n_episodes, self.seed)
        self.num_timesteps = int(self.model.num_timesteps)
        self.evaluations.append((self.num_timesteps, result))
        self.logger.record("eval/mean_return", result.mean)
        self.logger.record("eval/std_return", result.std)
        self.logger.record("eval/episodes", result.n_episodes, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)
        if self.verbose:
            print(f"Eval num_timesteps={self.num_timesteps}, mean return {result.summary()}")
        return result
