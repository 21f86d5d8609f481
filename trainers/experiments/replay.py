"""``dreps-gym replay MODEL.zip``: run a saved policy on its task, print what it does, and show it.

A learning curve says how good a policy is, not what it does. Replay runs the saved policy's mean (and
``n_samples`` draws from it) on the task, prints the reward and the task's figures, and writes a picture:

* the WAM tasks: a GIF or MP4 of the motion (PyBullet TinyRenderer frames along the trajectory), with the
  bottles down, crossed and path length, or the tracking error;
* the 2-D task: a PNG of the landscape at the task's scale with its optima, a batch of samples, the
  policy and the clusters DREPS forms from that batch (an inset zooms in when the policy is small);
* any wrapped Gymnasium env (``dreps_gym/Episodic-v0``, ``dreps_gym/*-linear-v0``): a GIF or MP4 of the
  policy mean's episode (seed ``seed``) through the env's ``rgb_array`` mode, drawing only the frames the
  film keeps, with the return and episode length, and with ``n_episodes`` the policy's score over that
  many evaluation episodes (:mod:`envs.evaluation`): mean, standard deviation and 95 % interval.

Every bottle result is learned on the fast kinematic backend; ``backend="pybullet"`` replays the same
policy in physics, which is how to see whether it really works.
"""

from __future__ import annotations

import argparse
import copy
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dreps_gym.validation import check_count
from trainers.experiments.video import VIDEO_SUFFIXES, fit_frames, frame_indices, write_png, write_video

#: The dreps-gym task of a model file, when its id is not stored: told apart by the saved env options,
#: then by the number of policy parameters.
_IDS_BY_KWARG = {
    "dreps_gym/WamBottles-v0": {"backend", "layout", "along_scale", "lateral_scale", "settle_time"},
    "dreps_gym/WamCircle-v0": {"demo_seed", "wrist_scale", "joint_scale", "acceleration_weight"},
    "dreps_gym/Multimodal2D-v0": {"psi", "dim", "n_optima", "radius"},
}
_IDS_BY_DIM = {20: "dreps_gym/WamBottles-v0", 84: "dreps_gym/WamCircle-v0", 2: "dreps_gym/Multimodal2D-v0"}
WAM_IDS = ("dreps_gym/WamBottles-v0", "dreps_gym/WamCircle-v0")
PICTURE_IDS = ("dreps_gym/Multimodal2D-v0",)
DEFAULT_FPS = 10
DEFAULT_FRAMES = 40
DEFAULT_SIZE = (160, 120)
#: A Gymnasium episode's frames: every step, up to this many (evenly thinned beyond).
GYM_MAX_FRAMES = 1000
GYM_SIZE = (320, 320)


def replay(
    model_path: str | Path,
    n_samples: int = 0,
    backend: str | None = None,
    out: str | Path | None = None,
    seed: int = 0,
    fps: int | None = None,
    env_id: str | None = None,
    n_frames: int | None = None,
    size: tuple[int, int] | None = None,
    verbose: bool = True,
    n_episodes: int = 1,
    summary: str | Path | None = None,
) -> dict[str, Any]:
    """Replay a model saved by ``EpisodicTrainer.save``; return (and print) what its policy does.

    :param n_samples: policy samples run besides the mean (drawn with ``seed``).
    :param backend: bottles only: ``"pybullet"`` or ``"kinematic"`` instead of the saved backend.
    :param out: the file to write: ``.gif`` or ``.mp4`` for the WAM tasks and the Gymnasium envs, ``.png``
        for the 2-D task; default ``<model>_replay.gif`` / ``.png`` beside the model file.
    :param env_id: the task's id, when it cannot be told from the model file.
    :param n_frames, size, fps: the animation's frame count (WAM: 40; Gymnasium: every step), ``(width,
        height)`` (WAM: 160x120; Gymnasium: fit into 320x320) and frame rate (WAM: 10; Gymnasium: the env's
        ``render_fps``, slowed by the thinning so the film runs in real time, at most 50).
    :param n_episodes: Gymnasium envs: evaluation episodes of the policy mean (:mod:`envs.evaluation`,
        seeds fixed by ``seed``); the filmed episode is the one of seed ``seed``.
    :param summary: also write the policy mean's result as one Markdown line (a README caption) here.
    :returns: ``{"env_id", "env_kwargs", "mean": {reward and info}, "samples": [...], "out", "frames"}``
        plus, for Gymnasium envs, ``"episodes"`` (return and length of each).
    """
    from trainers.trainer import EpisodicTrainer

    n_samples = check_count(n_samples, "n_samples", 0, 10_000)
    seed = check_count(seed, "seed", 0)
    if fps is not None:
        fps = check_count(fps, "fps", 1, 100)
    n_episodes = check_count(n_episodes, "n_episodes", 1, 10_000)
    if n_frames is not None:
        n_frames = check_count(n_frames, "n_frames", 2, 10_000)
    model_path = model_file(model_path)
    model = EpisodicTrainer.load(model_path)
    env_id, kwargs = task_of(model, env_id, backend)
    what = _Request(_output_path(model_path, out, env_id), n_samples, seed, fps, n_frames, size, n_episodes)
    if env_id in WAM_IDS or env_id in PICTURE_IDS:
        if n_episodes != 1:
            raise ValueError(f"n_episodes: {env_id} is deterministic; it applies to Gymnasium envs")
        result = _replay_task(model, env_id, kwargs, what)
    else:
        result = _replay_gym(model_path, env_id, kwargs, what)
    result["out"] = str(what.path)
    if summary is not None:
        Path(summary).parent.mkdir(parents=True, exist_ok=True)
        Path(summary).write_text(format_summary(result) + "\n", encoding="utf-8")
    if verbose:
        print(format_result(result))
    return result


#: Members only a stable-baselines3 zip has (``BaseAlgorithm.save``); a dreps-gym model file has none.
_SB3_MEMBERS = frozenset({"_stable_baselines3_version", "policy.pth"})


def model_file(path: str | Path, command: str = "replay") -> Path:
    """The model file to run: ``path``, or the ``model.zip`` of a run folder; a ``ValueError`` (naming
    ``command``) when there is none, or when it is an SB3 agent's zip (the commands run the episodic
    policies; SB3 loads its own)."""
    path = Path(path)
    if path.is_dir():
        if not (path / "model.zip").is_file():
            raise ValueError(f"{command}: the folder {path} holds no model.zip (train writes one per run)")
        path = path / "model.zip"
    if not path.is_file():
        raise ValueError(f"{command}: no model file at {path}")
    if _is_sb3_zip(path):
        raise ValueError(
            f"{command}: {path} is a stable-baselines3 agent's model, not a dreps-gym one; load it with "
            "PPO.load(path) (or SAC/TD3/A2C.load, as trained) and run it with model.predict"
        )
    return path


def _is_sb3_zip(path: Path) -> bool:
    """True for a zip holding SB3's members (a damaged zip is left for the model loader to name)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return bool(_SB3_MEMBERS & set(archive.namelist()))
    except (zipfile.BadZipFile, OSError):
        return False


@dataclass(frozen=True)
class _Request:
    """What to write and run: the output file, samples, seed and the film's settings."""

    path: Path
    n_samples: int
    seed: int
    fps: int | None
    n_frames: int | None
    size: tuple[int, int] | None
    n_episodes: int


def _replay_task(model: Any, env_id: str, kwargs: dict[str, Any], what: _Request) -> dict[str, Any]:
    """The WAM tasks (a film of the motion) and the 2-D task (a picture of the policy)."""
    import gymnasium as gym

    env = gym.make(env_id, render_mode="rgb_array", **kwargs).unwrapped
    try:
        result = _evaluate_rows(model.policy, env, env_id, kwargs, what.n_samples, what.seed)
        if env_id in WAM_IDS:
            width, height = what.size or DEFAULT_SIZE
            frames = env.render_trajectory(
                model.policy.mean, n_frames=what.n_frames or DEFAULT_FRAMES, width=width, height=height
            )
            write_video(what.path, frames, what.fps or DEFAULT_FPS)
            result["frames"] = len(frames)
        else:
            write_png(what.path, _policy_picture(model, env, what.seed))
            result["frames"] = 1
    finally:
        env.close()
    return result


def _replay_gym(
    model_path: str | Path, env_id: str, kwargs: dict[str, Any], what: _Request
) -> dict[str, Any]:
    """A wrapped Gymnasium env: the mean's episodes (the first one filmed) and the samples' returns."""
    import gymnasium as gym

    from envs.evaluation import evaluate_theta
    from envs.recording import record_episode
    from envs.wrappers import EpisodicWrapper
    from trainers.rollouts import importable_id
    from trainers.trainer import EpisodicTrainer

    env = gym.make(importable_id(env_id), **kwargs)
    try:
        wrapper = env.unwrapped
        if not isinstance(wrapper, EpisodicWrapper):
            raise ValueError(
                f"replay cannot show {env_id}: it is neither a dreps-gym task nor a wrapped Gymnasium env"
            )
        # with the env, load puts the saved observation normaliser back; the rollouts stay here
        model = EpisodicTrainer.load(model_path, env=env, rollout_backend="local")
        wrapper.update_normalizer = False
        size, seed, mean = what.size or GYM_SIZE, what.seed, model.policy.mean
        # the episode's length first (no drawing), so that only the frames the film keeps are drawn
        length = record_episode(wrapper, mean, seed, render=False).length
        keep = frame_indices(length + 1, what.n_frames or GYM_MAX_FRAMES)
        filmed = record_episode(wrapper, mean, seed, render=True, size=size, frames_at=keep)
        frames = fit_frames(filmed.frames, size)
        write_video(what.path, frames, what.fps or _real_time_fps(wrapper, length + 1, len(frames)))
        mean_row: dict[str, Any] = {"reward": filmed.episode_return, "length": filmed.length}
        episode_rows = [{"return": filmed.episode_return, "length": filmed.length}]
        if what.n_episodes > 1:  # scored as every policy is (envs.evaluation), not on the filmed seed
            score = evaluate_theta(wrapper, mean, what.n_episodes, seed)
            low, high = score.interval()
            mean_row.update(reward=score.mean, reward_std=score.std, interval=(low, high))
            episode_rows = [{"return": float(r)} for r in score.returns]
        samples = model.policy.sample(what.n_samples, np.random.default_rng(seed))
        sample_rows = [
            {"reward": r.episode_return, "length": r.length}
            for r in (record_episode(wrapper, theta, seed, render=False) for theta in samples)
        ]
    finally:
        env.close()
    return {
        "env_id": env_id,
        "env_kwargs": kwargs,
        "mean": mean_row,
        "samples": sample_rows,
        "episodes": episode_rows,
        "seed": seed,
        "frames": len(frames),
    }


def _real_time_fps(wrapper: Any, recorded: int, kept: int) -> int:
    """The env's ``render_fps`` divided by the thinning, within 1..50 (browsers slow GIFs beyond 50)."""
    native = float((wrapper.inner.metadata or {}).get("render_fps") or DEFAULT_FPS)
    return int(min(50, max(1, round(native * kept / max(recorded, 1)))))


def _evaluate_rows(
    policy: Any, env: Any, env_id: str, kwargs: dict[str, Any], n_samples: int, seed: int
) -> dict[str, Any]:
    thetas = np.vstack([policy.mean[None, :], policy.sample(n_samples, np.random.default_rng(seed))])
    rewards, info = env.evaluate_batch(thetas)
    rows = [_row(float(rewards[k]), info, k) for k in range(len(thetas))]
    return {"env_id": env_id, "env_kwargs": kwargs, "mean": rows[0], "samples": rows[1:]}


def task_of(model: Any, env_id: str | None, backend: str | None) -> tuple[str, dict[str, Any]]:
    """The registered env id and ``gym.make`` options of a loaded model (``backend`` overriding the saved
    one). Ids are compared as Gymnasium registered them: ``dreps_gym:dreps_gym/WamBottles-v0`` (the form
    worker processes make) is ``dreps_gym/WamBottles-v0``."""
    from trainers.rollouts import registered_id

    kwargs = dict(getattr(model, "env_kwargs", None) or {})
    if env_id is None:
        env_id = getattr(model, "env_id", None)
    if env_id is None:
        env_id = next((i for i, keys in _IDS_BY_KWARG.items() if keys & set(kwargs)), None)
    if env_id is None:
        env_id = _IDS_BY_DIM.get(int(np.size(model.policy.mean)))
    if env_id is None:
        raise ValueError("cannot tell the model's task from its file; pass env_id (--env ID)")
    env_id = registered_id(env_id)
    if backend is not None:
        if env_id != "dreps_gym/WamBottles-v0":
            raise ValueError(f"backend applies to dreps_gym/WamBottles-v0 only, not {env_id}")
        kwargs["backend"] = backend
    return env_id, kwargs


def _row(reward: float, info: Mapping[str, np.ndarray], k: int) -> dict[str, Any]:
    """Reward and the scalar info entries of rollout ``k`` as plain Python values."""
    row: dict[str, Any] = {"reward": reward}
    for key, values in info.items():
        value = np.asarray(values)[k]
        if value.ndim == 0:
            row[key] = value.item()
    return row


def format_result(result: Mapping[str, Any]) -> str:
    """Human-readable lines: the mean's reward and info, one line per sample, and the written file."""

    def line(label: str, row: Mapping[str, Any]) -> str:
        parts = [
            f"{key}={value:.4g}" if isinstance(value, float) else f"{key}={value}"
            for key, value in row.items()
        ]
        return f"{label}: " + " ".join(parts)

    lines = [f"{result['env_id']} {dict(result['env_kwargs'])}", line("mean", result["mean"])]
    episodes = result.get("episodes") or []
    if len(episodes) > 1:
        mean = result["mean"]
        low, high = mean["interval"]
        lines.append(
            f"policy mean over {len(episodes)} evaluation episodes (seed {result.get('seed', 0)}): return "
            f"{mean['reward']:.4g} ± {mean['reward_std']:.3g} (std), 95 % interval of the mean "
            f"[{low:.4g}, {high:.4g}]"
        )
    lines += [line(f"sample {k}", row) for k, row in enumerate(result["samples"])]
    if result.get("out"):
        lines.append(f"wrote {result['out']} ({result['frames']} frame{'s' * (result['frames'] != 1)})")
    return "\n".join(lines)


def format_summary(result: Mapping[str, Any]) -> str:
    """One Markdown line: what the policy mean did (a caption written by the command that filmed it)."""
    mean, episodes = result["mean"], result.get("episodes") or []
    if len(episodes) > 1:
        seed = result.get("seed", 0)
        what = (
            f"return {mean['reward']:.4g} ± {mean['reward_std']:.3g} (std over {len(episodes)} evaluation "
            f"episodes of seed {seed}), filmed episode (seed {seed}): length {mean['length']}"
        )
    else:
        what = ", ".join(
            f"{key.replace('_', ' ')} {value:.4g}"
            if isinstance(value, float)
            else f"{key.replace('_', ' ')} {value}"
            for key, value in mean.items()
        )
    inner = dict(result["env_kwargs"]).get("env_id")  # a wrapped Gymnasium env: name the env itself
    name = f"`{inner}` (episodic wrapper)" if inner else f"`{result['env_id']}`"
    return f"{name}, policy mean: {what}"


def _output_path(model_path: str | Path, out: str | Path | None, env_id: str) -> Path:
    suffixes = (".png",) if env_id in PICTURE_IDS else VIDEO_SUFFIXES
    if out is None:
        model_path = Path(model_path)
        return model_path.with_name(f"{model_path.stem}_replay{suffixes[0]}")
    path = Path(out)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"out must end in {' or '.join(suffixes)} for {env_id}, got {path}")
    return path


def _policy_picture(model: Any, env: Any, seed: int) -> np.ndarray:
    """The 2-D picture: one update's worth of samples, the policy and the clusters the strategy forms from
    them (a copy of the strategy is told the batch; the model is untouched), on the landscape at the
    task's scale. In more than two dimensions, the env's own render of the first two coordinates."""
    policy = model.policy
    thetas = policy.sample(int(model.n_rollouts), np.random.default_rng(seed))
    rewards, _ = env.evaluate_batch(thetas)
    info = dict(copy.deepcopy(model.strategy).tell(thetas, rewards) or {})
    if thetas.shape[1] != 2:
        env.set_render_policy(
            policy.mean, policy.cov, info.get("clusters_low") or (), info.get("clusters_high") or ()
        )
        return env.render()
    mean_reward = float(env.evaluate_batch(policy.mean[None, :])[0][0])
    title = (
        f"after {model.n_updates} updates: policy mean's reward {mean_reward:.4g} "
        f"(optimum {env.optimum_reward:.4g})"
    )
    return draw_landscape_2d(env, policy.mean, policy.cov, thetas, info, title)


#: Grid points per axis of the landscape (the whole frame, and the inset).
_GRID = 160
#: Below this share of the frame's width, the policy's 2-sigma ellipse gets an inset.
_INSET_SHARE = 0.05


def draw_landscape_2d(
    env: Any, mean: np.ndarray, cov: np.ndarray, thetas: np.ndarray, info: Mapping[str, Any], title: str
) -> np.ndarray:
    """The landscape over a frame holding every optimum and the policy, the optima marked; an inset zooms
    onto the policy when its 2-sigma ellipse is too small to see (a converged policy is ~1e-3 wide)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    optima = np.asarray(env.psi, dtype=np.float64)
    points = np.vstack([optima, mean[None, :]])
    centre, half = points.mean(axis=0), 0.5 * np.ptp(points, axis=0).max() + 1.0
    lo, hi = centre - half, centre + half
    fig = Figure(figsize=(6, 5.4), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    filled = _shade(ax, env, lo, hi)
    fig.colorbar(filled, ax=ax, label="reward", shrink=0.85)
    ax.plot(*optima.T, "w*", markersize=14, markeredgecolor="k", label="optima", zorder=5)
    _draw_policy(ax, mean, cov, thetas, info)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="θ₁", ylabel="θ₂", aspect="equal")
    ax.legend(loc="lower left", fontsize=8)
    spread = 2.0 * np.sqrt(np.linalg.eigvalsh(cov).max())
    if 2 * spread < _INSET_SHARE * (hi[0] - lo[0]):
        _inset(ax, env, mean, cov, thetas, info, spread)
    ax.set_title(title, fontsize=9)
    fig.subplots_adjust(left=0.1, right=0.95, bottom=0.08, top=0.93)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _shade(ax: Any, env: Any, lo: np.ndarray, hi: np.ndarray) -> Any:
    xs, ys = np.linspace(lo[0], hi[0], _GRID), np.linspace(lo[1], hi[1], _GRID)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    rewards = np.asarray(env.evaluate_batch(grid)[0]).reshape(_GRID, _GRID)
    return ax.contourf(xs, ys, rewards, levels=20, cmap="viridis")


def _draw_policy(
    ax: Any, mean: np.ndarray, cov: np.ndarray, thetas: np.ndarray, info: Mapping[str, Any]
) -> None:
    from trainers.callbacks import _ellipse

    ax.scatter(thetas[:, 0], thetas[:, 1], s=6, c="k", zorder=3, label="samples")
    for cluster_mean, cluster_cov in info.get("clusters_low") or []:
        _ellipse(ax, cluster_mean, cluster_cov, color="tab:red", style="--")
    for cluster_mean, cluster_cov in info.get("clusters_high") or []:
        _ellipse(ax, cluster_mean, cluster_cov, color="tab:orange", style="--")
    _ellipse(ax, mean, cov, color="white", style="-")
    ax.plot(*mean, "r+", markersize=12, markeredgewidth=2, zorder=6, label="policy mean")


def _inset(
    ax: Any,
    env: Any,
    mean: np.ndarray,
    cov: np.ndarray,
    thetas: np.ndarray,
    info: Mapping[str, Any],
    spread: float,
) -> None:
    half = max(3.0 * spread, 1e-9)
    inset = ax.inset_axes((0.58, 0.58, 0.4, 0.4))
    lo, hi = mean - half, mean + half
    _shade(inset, env, lo, hi)
    _draw_policy(inset, mean, cov, thetas, info)
    inset.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect="equal", xticks=[], yticks=[])
    inset.text(0.5, 0.03, f"zoom: ±{half:.2g}", transform=inset.transAxes, ha="center", color="w", fontsize=7)
    ax.indicate_inset_zoom(inset, edgecolor="white")


# ---------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``replay`` subcommand's arguments."""
    parser.add_argument("model", help="a model.zip written by train, or the run folder holding it")
    parser.add_argument("--n-samples", type=int, default=0, help="policy samples to run besides the mean")
    parser.add_argument(
        "--n-episodes",
        type=int,
        default=1,
        help="Gymnasium envs: score the policy mean over this many evaluation episodes (fixed seeds that "
        "training never draws): mean, std and 95 %% interval of the return",
    )
    parser.add_argument(
        "--backend",
        choices=("pybullet", "kinematic"),
        help="bottles: replay on this backend (physics: pybullet)",
    )
    parser.add_argument(
        "--out",
        help="the film (.gif, or .mp4 with the video extra) or, for the 2-D task, the .png to write; "
        "default beside the model",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the samples and the first episode")
    parser.add_argument(
        "--fps",
        type=int,
        help=f"frames per second (WAM tasks: {DEFAULT_FPS}; Gymnasium envs: real time, at most 50)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        help=f"frames of the film (WAM tasks: {DEFAULT_FRAMES}; Gymnasium envs: every step, evenly thinned "
        f"beyond {GYM_MAX_FRAMES})",
    )
    parser.add_argument(
        "--size",
        help="WIDTHxHEIGHT of the frames (WAM tasks: 160x120; Gymnasium envs: fitted into 320x320)",
    )
    parser.add_argument("--env", help="the task's Gymnasium id, if the model file does not tell")
    parser.add_argument("--summary", help="also write the policy mean's result as one Markdown line here")


def parse_size(text: str | None) -> tuple[int, int] | None:
    """``"160x120"`` -> ``(160, 120)``; None stays None."""
    if text is None:
        return None
    width, _, height = str(text).lower().partition("x")
    if not (width.isdigit() and height.isdigit() and int(width) >= 2 and int(height) >= 2):
        raise ValueError(f"--size must be WIDTHxHEIGHT, e.g. 160x120, got {text!r}")
    return int(width), int(height)


def run(args: argparse.Namespace) -> int:
    """Run ``replay`` from parsed arguments; a bad argument is a ``ValueError`` (exit 2 in the CLI)."""
    replay(
        args.model,
        n_samples=args.n_samples,
        backend=args.backend,
        out=args.out,
        seed=args.seed,
        fps=args.fps,
        env_id=args.env,
        n_frames=args.frames,
        size=parse_size(args.size),
        n_episodes=args.n_episodes,
        summary=args.summary,
    )
    return 0
