"""``dreps-gym replay MODEL.zip``: run a saved policy on its task, print what it does, and show it.

A learning curve says how good a policy is, not what it does. Replay runs the saved policy's mean (and
``n_samples`` draws from it) on the task, prints the reward and the task's figures (bottles down,
crossed, path length; tracking error), and writes a picture: for the WAM tasks an animated GIF of the
motion (PyBullet TinyRenderer frames along the trajectory), for the 2-D task a PNG of the landscape,
a batch of samples, the policy and the clusters DREPS forms from that batch, with axes.

Every bottle result is learned on the fast kinematic backend; ``backend="pybullet"`` replays the same
policy in physics, which is how to see whether it really works.
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: The dreps-gym task of a model file, when its id is not stored: told apart by the saved env options,
#: then by the number of policy parameters.
_IDS_BY_KWARG = {
    "dreps_gym/WamBottles-v0": {"backend", "layout", "along_scale", "lateral_scale", "settle_time"},
    "dreps_gym/WamCircle-v0": {"demo_seed", "wrist_scale", "joint_scale", "acceleration_weight"},
    "dreps_gym/Multimodal2D-v0": {"psi", "dim", "n_optima", "radius"},
}
_IDS_BY_DIM = {20: "dreps_gym/WamBottles-v0", 84: "dreps_gym/WamCircle-v0", 2: "dreps_gym/Multimodal2D-v0"}
WAM_IDS = ("dreps_gym/WamBottles-v0", "dreps_gym/WamCircle-v0")
DEFAULT_FPS = 10
DEFAULT_FRAMES = 40
DEFAULT_SIZE = (160, 120)


def replay(
    model_path: str | Path,
    n_samples: int = 0,
    backend: str | None = None,
    out: str | Path | None = None,
    seed: int = 0,
    fps: int = DEFAULT_FPS,
    env_id: str | None = None,
    n_frames: int = DEFAULT_FRAMES,
    size: tuple[int, int] = DEFAULT_SIZE,
    verbose: bool = True,
) -> dict[str, Any]:
    """Replay a model saved by ``EpisodicTrainer.save``; return (and print) what its policy does.

    :param n_samples: policy samples run besides the mean (drawn with ``seed``).
    :param backend: bottles only: ``"pybullet"`` or ``"kinematic"`` instead of the saved backend.
    :param out: the picture to write: ``.gif`` for the WAM tasks, ``.png`` for the 2-D task; default
        ``<model>_replay.gif`` / ``.png`` beside the model file.
    :param env_id: the task's id, when it cannot be told from the model file.
    :param n_frames, size, fps: the animation's frame count, ``(width, height)`` and frame rate.
    :returns: ``{"env_id", "env_kwargs", "mean": {reward and info}, "samples": [...], "out", "frames"}``.
    """
    import gymnasium as gym

    from envs import checks
    from trainers.trainer import EpisodicTrainer

    n_samples = checks.integer("n_samples", n_samples, 0, 10_000)
    seed = checks.integer("seed", seed, 0)
    fps = checks.integer("fps", fps, 1, 100)
    n_frames = checks.integer("n_frames", n_frames, 2, 1000)
    model = EpisodicTrainer.load(model_path)
    env_id, kwargs = _task_of(model, env_id, backend)
    env = gym.make(env_id, render_mode="rgb_array", **kwargs).unwrapped
    try:
        policy = model.policy
        thetas = np.vstack([policy.mean[None, :], policy.sample(n_samples, np.random.default_rng(seed))])
        rewards, info = env.evaluate_batch(thetas)
        rows = [_row(float(rewards[k]), info, k) for k in range(len(thetas))]
        result: dict[str, Any] = {
            "env_id": env_id,
            "env_kwargs": kwargs,
            "mean": rows[0],
            "samples": rows[1:],
        }
        path = _output_path(model_path, out, env_id)
        if env_id in WAM_IDS:
            frames = env.render_trajectory(policy.mean, n_frames=n_frames, width=size[0], height=size[1])
            write_gif(path, frames, fps)
            result["frames"] = len(frames)
        else:
            write_png(path, _policy_picture(model, env, seed))
            result["frames"] = 1
        result["out"] = str(path)
    finally:
        env.close()
    if verbose:
        print(format_result(result))
    return result


def _task_of(model: Any, env_id: str | None, backend: str | None) -> tuple[str, dict[str, Any]]:
    """The env id and ``gym.make`` options of a loaded model (``backend`` overriding the saved one)."""
    kwargs = dict(getattr(model, "env_kwargs", None) or {})
    if env_id is None:
        env_id = getattr(model, "env_id", None)
    if env_id is None:
        env_id = next((i for i, keys in _IDS_BY_KWARG.items() if keys & set(kwargs)), None)
    if env_id is None:
        env_id = _IDS_BY_DIM.get(int(np.size(model.policy.mean)))
    if env_id is None:
        raise ValueError("cannot tell the model's task from its file; pass env_id (--env ID)")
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
    lines += [line(f"sample {k}", row) for k, row in enumerate(result["samples"])]
    if result.get("out"):
        lines.append(f"wrote {result['out']} ({result['frames']} frame{'s' * (result['frames'] != 1)})")
    return "\n".join(lines)


def _output_path(model_path: str | Path, out: str | Path | None, env_id: str) -> Path:
    suffix = ".gif" if env_id in WAM_IDS else ".png"
    if out is None:
        model_path = Path(model_path)
        return model_path.with_name(f"{model_path.stem}_replay{suffix}")
    path = Path(out)
    if path.suffix.lower() != suffix:
        raise ValueError(f"out must end in {suffix} for {env_id}, got {path}")
    return path


def write_gif(path: str | Path, frames: list[np.ndarray], fps: int) -> None:
    """An endlessly looping GIF of RGB frames (Pillow, which matplotlib already depends on)."""
    image_module = _pillow()
    images = [image_module.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0, optimize=True
    )


def write_png(path: str | Path, image: np.ndarray) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    _pillow().fromarray(np.asarray(image, dtype=np.uint8)).save(path)


def _pillow() -> Any:
    try:
        from PIL import Image
    except ImportError as err:  # pragma: no cover - Pillow comes with matplotlib
        raise ImportError('replay needs Pillow: pip install "dreps-gym[replay]"') from err
    return Image


def _policy_picture(model: Any, env: Any, seed: int) -> np.ndarray:
    """The 2-D picture with axes: landscape, one update's worth of samples, the policy and the clusters
    the strategy forms from them (a copy of the strategy is told the batch; the model is untouched).
    In more than two dimensions, the env's own render of the first two coordinates."""
    from trainers.callbacks import PolicyImageCallback

    policy = model.policy
    thetas = policy.sample(int(model.n_rollouts), np.random.default_rng(seed))
    rewards, _ = env.evaluate_batch(thetas)
    info = dict(copy.deepcopy(model.strategy).tell(thetas, rewards) or {})
    if thetas.shape[1] != 2:
        env.set_render_policy(
            policy.mean, policy.cov, info.get("clusters_low") or (), info.get("clusters_high") or ()
        )
        return env.render()
    model.set_env(env)  # the callback shades the landscape from a copy of the model's env
    callback = PolicyImageCallback()
    callback.init_callback(model)
    return callback.draw(thetas, rewards, info)


# ---------------------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``replay`` subcommand's arguments."""
    parser.add_argument("model", help="a model.zip written by train")
    parser.add_argument("--n-samples", type=int, default=0, help="policy samples to run besides the mean")
    parser.add_argument(
        "--backend",
        choices=("pybullet", "kinematic"),
        help="bottles: replay on this backend (physics: pybullet)",
    )
    parser.add_argument("--out", help="GIF (WAM tasks) or PNG (2-D task) to write; default beside the model")
    parser.add_argument("--seed", type=int, default=0, help="seed of the samples")
    parser.add_argument("--fps", type=int, default=DEFAULT_FPS, help="frames per second of the GIF")
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="frames of the GIF")
    parser.add_argument("--size", default="160x120", help="WIDTHxHEIGHT of the GIF frames")
    parser.add_argument("--env", help="the task's Gymnasium id, if the model file does not tell")


def run(args: argparse.Namespace) -> int:
    """Run ``replay`` from parsed arguments; a bad argument is a ``ValueError`` (exit 2 in the CLI)."""
    width, _, height = str(args.size).lower().partition("x")
    if not (width.isdigit() and height.isdigit()):
        raise ValueError(f"--size must be WIDTHxHEIGHT, e.g. 160x120, got {args.size!r}")
    replay(
        args.model,
        n_samples=args.n_samples,
        backend=args.backend,
        out=args.out,
        seed=args.seed,
        fps=args.fps,
        env_id=args.env,
        n_frames=args.frames,
        size=(int(width), int(height)),
    )
    return 0
