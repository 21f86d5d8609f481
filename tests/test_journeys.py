"""What a new user runs into: the hints of a missing dependency or a misspelt name, train's and plot's
folders and figures, TensorBoard's points and images, and validate on a benchmark config."""

from __future__ import annotations

import contextlib
import glob
import inspect
import io
import math
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import dreps_gym  # noqa: F401  (registers the ids)
from envs.wrappers import dependency_hint
from trainers import DREPS, EpisodicTrainer
from trainers.arguments import TRAINER_KEYWORDS
from trainers.cli import main
from trainers.experiments.jobs import env_references, tb_log_interval
from trainers.experiments.plotting import Panel, draw_panels, read_curves, strategy_style

ROOT = Path(__file__).resolve().parents[1]
TINY: dict[str, Any] = {
    "name": "tiny",
    "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {}},
    "n_rollouts": 10,
    "updates": 45,
    "init_std": 1.0,
    "seeds": 1,
    "threshold": -11.53,
    "strategies": {"reps": {"n_reuse": 20}, "dreps": {"n_reuse": 20}},
}


def run(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def tiny_config(tmp_path: Path, **changes: Any) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY, **changes}), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------- hints and names
def test_a_missing_task_family_is_named_by_its_own_extra() -> None:
    """Box2D is Gymnasium's box2d extra, not the project's mujoco extra."""
    assert 'pip install "gymnasium[box2d]"' in dependency_hint("LunarLanderContinuous-v3")
    assert "mujoco" not in dependency_hint("LunarLanderContinuous-v3")
    assert 'pip install "dreps-gym[mujoco]"' in dependency_hint("Swimmer-v5")


def test_a_misspelt_trainer_keyword_is_suggested() -> None:
    with pytest.raises(ValueError, match=r"did you mean 'n_rollouts' \(a trainer argument\)"):
        DREPS("dreps_gym/Multimodal2D-v0", n_rollout=100)
    with pytest.raises(ValueError, match=r"did you mean 'epsilon' \(dreps\)"):
        DREPS("dreps_gym/Multimodal2D-v0", epsilom=0.5)


def test_the_trainer_keywords_listed_in_messages_are_the_trainers() -> None:
    parameters = inspect.signature(EpisodicTrainer.__init__).parameters
    assert set(TRAINER_KEYWORDS) == set(parameters) - {"self", "strategy_params"}


@pytest.mark.parametrize("make", ["trainer", "wrapper", "config"])
def test_a_misspelt_env_id_gets_a_did_you_mean(make: str, tmp_path: Path) -> None:
    """Gymnasium suggests nothing for a missing namespace; the project does, wherever an id is given."""
    wrong, right = "Multimodal2D-v0", "dreps_gym/Multimodal2D-v0"
    with pytest.raises(ValueError, match=f"did you mean '{right}'"):
        if make == "trainer":
            DREPS(wrong)
        elif make == "wrapper":
            gym.make("dreps_gym/Episodic-v0", env_id=wrong)
        else:
            from trainers.experiments.config import load_config

            load_config(tiny_config(tmp_path, env={"id": wrong, "kwargs": {}}))


# ----------------------------------------------------------------------------------- train and plot
def test_train_writes_curves_and_plot_takes_its_folders(tmp_path: Path) -> None:
    config = tiny_config(tmp_path, updates=3)
    out = tmp_path / "runs"
    code, _, err = run("train", str(config), "--out", str(out))
    assert code == 0, err
    folder = out / "tiny"
    for strategy in ("reps", "dreps"):
        curves = read_curves(folder / f"{strategy}_seed0_1" / "curves.csv")
        assert [c.strategy for c in curves] == [strategy] and len(curves[0].reward) == 4
    code, _, err = run("plot", str(folder), str(folder / "dreps_seed0_1"), "--out", str(tmp_path / "p.png"))
    assert code == 0 and (tmp_path / "p.png").is_file(), err
    code, _, err = run("plot", str(tmp_path / "empty"))
    assert code == 2 and "no curves.csv" in err


def test_panels_are_titled_by_folder_and_colours_follow_the_name(tmp_path: Path) -> None:
    config = tiny_config(tmp_path, updates=2)
    code, _, err = run("train", str(config), "--out", str(tmp_path / "a"))
    assert code == 0, err
    first = read_curves(tmp_path / "a" / "tiny" / "dreps_seed0_1" / "curves.csv")
    other = read_curves(tmp_path / "a" / "tiny" / "reps_seed0_1" / "curves.csv")
    alone = draw_panels([Panel("A", first)])
    together = draw_panels([Panel("B", [*other, *first])], order=["reps", "dreps"])
    colour_alone = {line.get_label(): line.get_color() for line in alone.axes[0].get_lines()}
    colour_together = {line.get_label(): line.get_color() for line in together.axes[0].get_lines()}
    assert colour_alone["dreps (1 seed)"] == colour_together["dreps (1 seed)"] == strategy_style("dreps")[0]
    assert strategy_style("my-strategy") == strategy_style("my-strategy")  # stable for unknown names too
    titles = [axis.get_title() for axis in draw_panels([Panel("runs/x", first), Panel("runs/y", first)]).axes]
    assert titles[:2] == ["runs/x", "runs/y"], "one run per strategy: no statistic in the title"


def test_the_circle_figure_draws_the_demonstration() -> None:
    references = env_references({"env": {"id": "dreps_gym/WamCircle-v0", "kwargs": {}}})
    assert "optimum" not in references and -0.05 < references["demonstration"] < 0.0
    figure = draw_panels([Panel("circle", [], references=references)])
    labels = [line.get_label() for line in figure.axes[0].get_lines()]
    assert any(label.startswith("demonstration (") for label in labels)


# -------------------------------------------------------------------------------------- TensorBoard
def _kl_steps(folder: Path) -> list[int]:
    events = EventAccumulator(glob.glob(str(folder / "events.out.tfevents.*"))[0])
    events.Reload()
    return [event.step for event in events.Scalars("train/kl")]


def test_train_and_compare_log_tensorboard_by_one_rule_and_train_draws_the_policy(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)  # 45 updates: a point every 3rd, and the first and the last
    code, _, err = run("train", str(config), "--strategy", "dreps", "--out", str(tmp_path / "t"))
    assert code == 0, err
    trained = tmp_path / "t" / "tiny" / "dreps_seed0_1"
    code, _, err = run("compare", str(config), "--strategy", "dreps", "--seeds", "1", "--jobs", "1",
                       "--no-progress", "--out", str(tmp_path / "c"))  # fmt: skip
    assert code == 0, err
    interval = tb_log_interval(TINY["updates"])
    assert interval == math.ceil(45 / 20) == 3
    expected = sorted({10, *range(10 * interval, 451, 10 * interval), 450})
    assert _kl_steps(trained) == _kl_steps(tmp_path / "c" / "tb" / "dreps_seed0_1") == expected
    images = EventAccumulator(glob.glob(str(trained / "events.out.tfevents.*"))[0])
    images.Reload()
    assert "train/policy_image" in images.Tags()["images"]


# ------------------------------------------------------------------------------------------ validate
def test_validate_knows_the_benchmark_schema(tmp_path: Path) -> None:
    for name in ("bench_paper", "bench_wam", "bench_bbob", "bench_ablation"):
        code, printed, err = run("validate", str(ROOT / "configs" / f"{name}.yaml"))
        assert code == 0 and "benchmark config" in printed, err
    bench = yaml.safe_load((ROOT / "configs" / "bench_paper.yaml").read_text(encoding="utf-8"))
    cases = {
        "budget_per_dimm": "budget_per_dimm: unknown key; did you mean 'budget_per_dim'",
        "strategy": "strategies.x.strategy: 'dreeps' is unknown",
        "param": "strategies.x.params: .* 'epsilom': did you mean 'epsilon'",
        "kind": r"problems\[0\].kind",
    }
    for case, message in cases.items():
        broken = dict(bench)
        if case == "budget_per_dimm":
            broken["budget_per_dimm"] = broken.pop("budget_per_dim")
        elif case == "strategy":
            broken["strategies"] = {"x": {"strategy": "dreeps", "n": 10}}
        elif case == "param":
            broken["strategies"] = {"x": {"strategy": "dreps", "n": 10, "params": {"epsilom": 1}}}
        else:
            broken["problems"] = [{"kind": "nope"}]
        path = tmp_path / f"{case}.yaml"
        path.write_text(yaml.safe_dump(broken), encoding="utf-8")
        code, _, err = run("validate", str(path))
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert re.search(message, err), err
