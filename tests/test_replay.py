"""``replay``: a saved policy runs on its task, prints its result and writes a GIF (WAM) or PNG (2-D)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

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
