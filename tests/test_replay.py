"""``replay``: a saved policy runs on its task, prints its result and writes a GIF (WAM) or PNG (2-D)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from envs.recording import record_episode
from trainers.cli import main
from trainers.experiments.replay import replay
from trainers.trainer import EpisodicTrainer


def _saved_model(tmp_path: Path, env_id: str, name: str, learn: int = 0, **env_kwargs: object) -> Path:
    model = EpisodicTrainer(env_id, strategy="dreps", n_rollouts=10, seed=0, env_kwargs=env_kwargs)
    if learn:
        model.learn(learn)
    path = tmp_path / f"{name}.zip"
    model.save(path)
    if model.env is not None:
        model.env.close()
    return path


def _distinct_frames(path: Path) -> int:
    with Image.open(path) as gif:
        return len({frame.convert("RGB").tobytes() for frame in ImageSequence.Iterator(gif)})


def test_bottles_learned_on_kinematic_replays_in_physics(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    model = _saved_model(tmp_path, "dreps_gym/WamBottles-v0", "bottles", backend="kinematic")
    gif = tmp_path / "bottles.gif"
    result = replay(model, n_samples=2, backend="pybullet", out=gif, n_frames=4, size=(40, 30))
    assert result["env_kwargs"]["backend"] == "pybullet" and result["frames"] == 4
    assert {"reward", "bottles_down", "crossed", "length", "tracking_error"} <= set(result["mean"])
    assert len(result["samples"]) == 2
    assert _distinct_frames(gif) > 1
    printed = capsys.readouterr().out
    assert "mean: reward=" in printed and "bottles_down=" in printed and "crossed=" in printed
    assert f"wrote {gif}" in printed
    # the straight line (θ = 0, the untrained mean) knocks both bottles in physics too
    assert result["mean"]["bottles_down"] == 2 and result["mean"]["crossed"] is False


def test_cli_replay_of_the_circle_task(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    model = _saved_model(tmp_path, "dreps_gym/WamCircle-v0", "circle")
    code = main(["replay", str(model), "--frames", "3", "--size", "32x24", "--fps", "5"])
    assert code == 0
    gif = tmp_path / "circle_replay.gif"
    assert _distinct_frames(gif) > 1
    assert "tracking_error=" in capsys.readouterr().out


def test_2d_replay_writes_a_policy_picture(tmp_path: Path) -> None:
    model = _saved_model(tmp_path, "dreps_gym/Multimodal2D-v0", "mm", learn=20)
    out = tmp_path / "policy.png"
    result = replay(model, out=out, verbose=False)
    with Image.open(out) as picture:
        assert picture.size[0] > 100 and len(np.unique(np.asarray(picture.convert("L")))) > 10
    assert "nearest_optimum" in result["mean"]


def test_replay_refuses_bad_requests(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    model = _saved_model(tmp_path, "dreps_gym/Multimodal2D-v0", "mm")
    with pytest.raises(ValueError, match="backend"):
        replay(model, backend="pybullet")
    with pytest.raises(ValueError, match="out"):
        replay(model, out=tmp_path / "x.gif")
    with pytest.raises(ValueError, match="n_samples"):
        replay(model, n_samples=-1)
    assert main(["replay", str(model), "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err


def test_a_model_written_by_train_replays(tmp_path: Path) -> None:
    """``train`` saves the worker form of the id (``dreps_gym:dreps_gym/...``): replay compares ids as
    Gymnasium registered them, so the backend option and the GIF apply."""
    from trainers.rollouts import importable_id

    model = _saved_model(tmp_path, importable_id("dreps_gym/WamBottles-v0"), "bottles", backend="kinematic")
    result = replay(
        model, backend="pybullet", out=tmp_path / "b.gif", n_frames=3, size=(32, 24), verbose=False
    )
    assert result["env_id"] == "dreps_gym/WamBottles-v0" and result["frames"] == 3


def _wrapped_model(tmp_path: Path, env_id: str, learn: int) -> Path:
    from trainers.rollouts import importable_id

    model = EpisodicTrainer(
        importable_id("dreps_gym/Episodic-v0"),
        strategy="dreps",
        n_rollouts=10,
        seed=0,
        init_std=0.5,
        env_kwargs={"env_id": env_id, "policy": "linear"},
    )
    model.learn(learn)
    path = tmp_path / "model.zip"
    model.save(path)
    model.env.close()
    return path


def test_a_wrapped_mujoco_model_replays_as_a_film(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The film draws only the frames it keeps; --n-episodes is the policy's score (envs.evaluation)."""
    import gymnasium as gym

    import envs.recording as recording
    from envs.evaluation import evaluate_theta

    drawn: list[int] = []
    draw = recording._frame
    monkeypatch.setattr(recording, "_frame", lambda env: drawn.append(1) or draw(env))
    model = _wrapped_model(tmp_path, "InvertedPendulum-v5", learn=20)
    gif = tmp_path / "ip.gif"
    result = replay(model, out=gif, n_frames=5, size=(48, 48), n_episodes=3, n_samples=1)
    assert _distinct_frames(gif) >= 2 and result["frames"] == 5 and len(drawn) == 5
    episodes = result["episodes"]
    assert len(episodes) == 3
    assert result["mean"]["reward"] == pytest.approx(np.mean([e["return"] for e in episodes]))
    printed = capsys.readouterr().out
    assert "policy mean over 3 evaluation episodes (seed 0): return" in printed and "95 % interval" in printed
    # the score is the evaluation's; the film's episode is the one training would see for seed 0
    env = gym.make("dreps_gym/Episodic-v0", env_id="InvertedPendulum-v5")
    loaded = EpisodicTrainer.load(model, env=env)
    score = evaluate_theta(env.unwrapped, loaded.policy.mean, 3, 0)
    assert [e["return"] for e in episodes] == score.returns.tolist()
    again = record_episode(env.unwrapped, loaded.policy.mean, 0, render=False)
    assert again.length == result["mean"]["length"]
    env.close()


def test_replay_writes_an_mp4(tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")  # the video extra
    model = _wrapped_model(tmp_path, "MountainCarContinuous-v0", learn=10)
    mp4 = tmp_path / "mc.mp4"
    replay(model, out=mp4, n_frames=6, size=(61, 41), verbose=False)
    assert mp4.stat().st_size > 500 and mp4.read_bytes()[4:8] == b"ftyp"


def test_replay_of_a_wrapped_env_refuses_a_png(tmp_path: Path) -> None:
    model = _wrapped_model(tmp_path, "MountainCarContinuous-v0", learn=10)
    with pytest.raises(ValueError, match=r"out must end in \.gif or \.mp4"):
        replay(model, out=tmp_path / "x.png")
    with pytest.raises(ValueError, match="n_episodes"):
        replay(_saved_model(tmp_path, "dreps_gym/Multimodal2D-v0", "mm"), n_episodes=2)


def test_the_2d_picture_shows_the_task_at_its_scale_and_zooms_onto_a_small_policy(monkeypatch) -> None:
    """A converged policy (std 1e-6) must not shrink the frame to 1e-6: the optima stay in view and an
    inset shows the policy."""
    import gymnasium as gym

    import trainers.experiments.replay as replay_module

    env = gym.make("dreps_gym/Multimodal2D-v0").unwrapped
    seen: dict[str, object] = {}
    original = replay_module._shade

    def shade(ax, env_, lo, hi):
        seen.setdefault("frames", []).append((np.array(lo), np.array(hi)))
        return original(ax, env_, lo, hi)

    monkeypatch.setattr(replay_module, "_shade", shade)
    mean, cov = env.psi[0].copy(), np.eye(2) * 1e-12
    thetas = mean + 1e-6 * np.random.default_rng(0).standard_normal((10, 2))
    image = replay_module.draw_landscape_2d(env, mean, cov, thetas, {}, "converged")
    (lo, hi), (inset_lo, inset_hi) = seen["frames"]
    assert np.all(lo < env.psi.min(axis=0) - 0.9) and np.all(hi > env.psi.max(axis=0) + 0.9)
    assert np.all(inset_hi - inset_lo < 1e-4) and np.all(inset_lo < mean) and np.all(mean < inset_hi)
    assert image.ndim == 3 and image.shape[2] == 3
    seen.clear()
    replay_module.draw_landscape_2d(env, np.zeros(2), np.eye(2), thetas, {}, "wide")
    assert len(seen["frames"]) == 1  # no inset for a policy one can see
    env.close()


def test_replay_writes_a_caption_of_what_it_filmed(tmp_path: Path) -> None:
    model = _wrapped_model(tmp_path, "InvertedPendulum-v5", learn=10)
    caption = tmp_path / "watch" / "ip.md"
    result = replay(model, out=tmp_path / "ip.gif", n_frames=3, n_episodes=2, summary=caption, verbose=False)
    text = caption.read_text(encoding="utf-8")
    assert text.startswith("`InvertedPendulum-v5` (episodic wrapper), policy mean: return ")
    assert "over 2 evaluation episodes of seed 0" in text
    assert f"{result['mean']['reward']:.4g}" in text
    bottles = _saved_model(tmp_path, "dreps_gym/WamBottles-v0", "b", backend="kinematic")
    replay(bottles, out=tmp_path / "b.gif", n_frames=2, size=(32, 24), summary=caption, verbose=False)
    assert "bottles down 2" in caption.read_text(encoding="utf-8")


def test_cli_replay_of_a_run_folder_takes_its_model_zip(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    _saved_model(folder, "dreps_gym/Multimodal2D-v0", "model", learn=20)
    assert main(["replay", str(folder)]) == 0
    assert f"wrote {folder / 'model_replay.png'}" in capsys.readouterr().out
    assert (folder / "model_replay.png").stat().st_size > 5_000


def test_cli_replay_of_a_missing_file_or_an_empty_folder_is_one_line(
    tmp_path: Path, error_line: Callable[[], str]
) -> None:
    assert main(["replay", str(tmp_path / "missing.zip")]) == 2
    assert error_line() == f"dreps-gym: error: replay: no model file at {tmp_path / 'missing.zip'}"
    assert main(["replay", str(tmp_path)]) == 2
    assert f"the folder {tmp_path} holds no model.zip" in error_line()


def test_cli_replay_of_an_sb3_model_points_to_its_load(tmp_path: Path, error_line: Callable[[], str]) -> None:
    from stable_baselines3 import PPO

    path = tmp_path / "ppo.zip"
    PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=32, device="cpu").save(path)
    assert main(["replay", str(path)]) == 2
    line = error_line()
    assert "is a stable-baselines3 agent's model" in line and "PPO.load(path)" in line
