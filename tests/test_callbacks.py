"""SB3's own callbacks drive the trainer unchanged; TensorBoard holds every documented tag."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    ProgressBarCallback,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from test_trainer import CEM, MULTIMODAL, QuadEnv

from trainers import DREPS, REPS, EpisodicTrainer
from trainers.callbacks import IMAGE_TAG, PolicyImageCallback, RolloutProgressBar
from trainers.trainer import GUARD_CODES

DOCS = Path(__file__).resolve().parents[1] / "docs" / "tensorboard.md"


class Recorder(BaseCallback):
    """Counts the hooks and keeps what ``self.locals`` held at each."""

    def __init__(self, stop_after: int | None = None) -> None:
        super().__init__()
        self.stop_after = stop_after
        self.starts = self.rollout_starts = self.rollout_ends = self.ends = 0
        self.step_rewards: list[float] = []
        self.update_locals_seen: list[dict[str, Any]] = []

    def _on_training_start(self) -> None:
        self.starts += 1

    def _on_rollout_start(self) -> None:
        self.rollout_starts += 1

    def _on_step(self) -> bool:
        self.step_rewards.append(float(self.locals["reward"]))
        assert self.locals["dones"].all() and len(self.locals["infos"]) == 1
        return self.stop_after is None or self.n_calls < self.stop_after

    def _on_rollout_end(self) -> None:
        self.rollout_ends += 1
        keep = ("thetas", "rewards", "info", "policy_mean_reward")
        self.update_locals_seen.append({k: self.locals[k] for k in keep})

    def _on_training_end(self) -> None:
        self.ends += 1


def test_hooks_once_per_rollout_and_per_update_with_the_update_in_locals() -> None:
    recorder = Recorder()
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=25, seed=0).learn(100, callback=recorder)
    assert recorder.n_calls == model.num_timesteps == 100
    assert recorder.rollout_starts == recorder.rollout_ends == model.n_updates == 4
    assert recorder.starts == recorder.ends == 1
    last = recorder.update_locals_seen[-1]
    assert last["thetas"].shape == (25, 2) and last["rewards"].shape == (25,)
    np.testing.assert_array_equal(last["rewards"], recorder.step_rewards[-25:])
    assert {"kl", "eta", "nu", "omega", "guard", "ess"} <= set(last["info"])
    assert np.isfinite(last["policy_mean_reward"])


def test_on_step_false_stops_within_the_batch_and_skips_the_update() -> None:
    recorder = Recorder(stop_after=30)
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=20, seed=0).learn(200, callback=recorder)
    assert model.num_timesteps == recorder.n_calls == 30
    assert model.n_updates == 1 and recorder.ends == 1


def test_eval_callback_with_reward_threshold_stops_training_early(tmp_path: Path) -> None:
    eval_env = Monitor(gym.make(MULTIMODAL))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-11.53, verbose=0)
    evaluate = EvalCallback(
        eval_env,
        callback_on_new_best=stop,
        n_eval_episodes=1,
        eval_freq=100,
        best_model_save_path=str(tmp_path),
        log_path=str(tmp_path),
        verbose=0,
    )
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=100, seed=0).learn(100 * 60, callback=evaluate)
    assert evaluate.n_calls == model.num_timesteps
    assert model.num_timesteps < 100 * 60, "the threshold should have stopped training early"
    assert evaluate.best_mean_reward >= -11.53
    assert evaluate.last_mean_reward >= -11.53
    first_eval = np.load(tmp_path / "evaluations.npz")["results"][0, 0]
    assert first_eval < -11.53, "the first evaluation must be below the threshold, else the test is void"
    best = DREPS.load(tmp_path / "best_model.zip", env=gym.make(MULTIMODAL))
    reward, _ = evaluate_policy(best, Monitor(gym.make(MULTIMODAL)), n_eval_episodes=2)
    assert reward >= -11.53


def test_checkpoint_callback_writes_loadable_checkpoints(tmp_path: Path) -> None:
    checkpoints = CheckpointCallback(save_freq=40, save_path=str(tmp_path), name_prefix="cem")
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=20, seed=0).learn(120, callback=checkpoints)
    assert checkpoints.n_calls == model.num_timesteps == 120
    names = sorted(p.name for p in tmp_path.glob("*.zip"))
    assert names == ["cem_120_steps.zip", "cem_40_steps.zip", "cem_80_steps.zip"]
    restored = EpisodicTrainer.load(tmp_path / "cem_120_steps.zip", env=QuadEnv())
    assert restored.num_timesteps == 120


def test_callback_list_plain_list_function_and_progress_bar(tmp_path: Path) -> None:
    calls: list[int] = []

    def count(locals_: dict[str, Any], globals_: dict[str, Any]) -> bool:
        calls.append(locals_["self"].num_timesteps if "self" in locals_ else 1)
        return True

    first, second = Recorder(), Recorder()
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=10, seed=0)
    model.learn(30, callback=CallbackList([first, CheckpointCallback(10, str(tmp_path))]), progress_bar=True)
    model.learn(30, callback=[second], reset_num_timesteps=False, progress_bar=True)
    model.learn(20, callback=count)
    assert first.n_calls == 30 and second.n_calls == 30 and len(calls) == 20
    assert len(list(tmp_path.glob("*.zip"))) == 3


def test_sb3_progress_bar_callback_unchanged() -> None:
    bar = ProgressBarCallback()
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=10, seed=0).learn(50, callback=bar)
    assert bar.pbar.n == bar.pbar.total == model.num_timesteps == 50


def test_progress_bar_counts_rollouts_even_with_two_envs() -> None:
    bar = RolloutProgressBar()
    model = EpisodicTrainer(MULTIMODAL, strategy="reps", n_rollouts=10, seed=0, n_envs=2)
    try:
        model.learn(30, callback=bar)
    finally:
        model.get_env().close()
    assert model.get_env().num_envs == 2 and bar.pbar.n == bar.pbar.total == model.num_timesteps == 30


def test_evaluate_policy_deterministic_is_the_reward_of_the_mean() -> None:
    env = gym.make(MULTIMODAL)
    model = DREPS(env, n_rollouts=50, seed=1).learn(150)
    mean_reward, std_reward = evaluate_policy(model, Monitor(gym.make(MULTIMODAL)), n_eval_episodes=3)
    expected, _ = env.unwrapped.evaluate_batch(model.predict(None, deterministic=True)[0][None])
    # Monitor rounds episode rewards to 6 decimals
    assert mean_reward == pytest.approx(expected[0], abs=1e-6) and std_reward == pytest.approx(0.0, abs=1e-6)
    # the trainer evaluates the float64 mean, predict returns the action space's float32
    assert model.policy_mean_reward() == pytest.approx(expected[0], abs=1e-5)


def test_policy_mean_reward_is_that_of_the_mean_which_drew_the_batch() -> None:
    means: list[np.ndarray] = []
    logged: list[float] = []

    class Watch(BaseCallback):
        def _on_rollout_start(self) -> None:
            means.append(self.model.strategy.mean.copy())  # the policy about to draw the batch

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            logged.append(self.locals["policy_mean_reward"])

    env = gym.make(MULTIMODAL)
    model = DREPS(env, n_rollouts=30, seed=2).learn(90, callback=Watch())
    expected, _ = env.unwrapped.evaluate_batch(np.array(means))
    np.testing.assert_allclose(logged, expected, rtol=0, atol=1e-12)
    assert logged[0] == pytest.approx(-22.5, abs=1e-9)  # the initial mean, the origin (paper eq. 12)
    assert model.last_policy_mean_reward == logged[-1]


# ---------------------------------------------------------------------------------------------- TensorBoard
def documented_tags() -> set[str]:
    """Every tag in the table of docs/tensorboard.md (rows start with | `namespace/tag` |)."""
    return set(re.findall(r"^\| `([a-z_]+/[a-z_0-9]+)` \|", DOCS.read_text(encoding="utf-8"), flags=re.M))


def read_events(folder: Path) -> EventAccumulator:
    (event_file,) = folder.rglob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(event_file), size_guidance={"images": 0, "scalars": 0})
    accumulator.Reload()
    return accumulator


def test_event_file_holds_exactly_the_documented_tags(tmp_path: Path) -> None:
    model = DREPS(
        gym.make(MULTIMODAL), n_rollouts=50, seed=0, tensorboard_log=str(tmp_path), image_interval=2
    )
    model.learn(50 * 3, tb_log_name="tags")
    events = read_events(tmp_path / "tags_1")
    logged = set(events.Tags()["scalars"]) | set(events.Tags()["images"])
    # train/stopped is written only once a strategy reports a stop of its own (IPOP, the step-size cap);
    # the eval/ tags only by the EvaluationCallback on a step env (tests/test_evaluation.py)
    assert logged == documented_tags() - {"train/stopped", "eval/mean_return", "eval/std_return"}
    assert len(events.Scalars("train/kl")) == 3 and len(events.Images(IMAGE_TAG)) == 2  # updates 1 and 3
    assert [e.step for e in events.Scalars("rollout/ep_rew_mean")] == [50, 100, 150]
    assert {e.value for e in events.Scalars("train/guard")} <= set(GUARD_CODES.values())


def test_docs_list_every_guard_code() -> None:
    text = DOCS.read_text(encoding="utf-8")
    for name, code in GUARD_CODES.items():
        assert re.search(rf"\| {code} \| `{re.escape(name)}` \|", text), name


def test_log_interval_and_resumed_runs_share_the_folder(tmp_path: Path) -> None:
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=10, seed=0, tensorboard_log=str(tmp_path))
    model.learn(40, tb_log_name="run", log_interval=2)
    model.learn(20, tb_log_name="run", log_interval=2, reset_num_timesteps=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run_1"]
    model.logger.close()
    steps = sorted(
        {e.step for f in (tmp_path / "run_1").glob("events*") for e in _scalars(f, "rollout/ep_rew_mean")}
    )
    assert steps == [10, 20, 40, 60]  # update 1 (the first), 2 and 4, then 6 (both the 2nd and the last)


@pytest.mark.parametrize(
    ("log_interval", "updates"), [(5, [1, 5, 7]), (0, [1, 7]), (1, [1, 2, 3, 4, 5, 6, 7])]
)
def test_first_and_last_updates_are_always_logged(
    tmp_path: Path, log_interval: int, updates: list[int]
) -> None:
    """A log_interval that does not divide the number of updates lost the tail."""
    model = REPS(QuadEnv(), n_rollouts=10, seed=0, tensorboard_log=str(tmp_path))
    model.learn(70, tb_log_name="tail", log_interval=log_interval)
    model.logger.close()
    events = read_events(tmp_path / "tail_1")
    for tag in ("rollout/ep_rew_mean", "train/kl", "time/fps"):
        assert [e.step for e in events.Scalars(tag)] == [10 * u for u in updates], tag


def _scalars(event_file: Path, tag: str) -> list[Any]:
    accumulator = EventAccumulator(str(event_file), size_guidance={"scalars": 0})
    accumulator.Reload()
    return accumulator.Scalars(tag) if tag in accumulator.Tags()["scalars"] else []


def test_policy_image_shows_something_and_only_for_2d(tmp_path: Path) -> None:
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=50, seed=0).learn(50)
    painter = PolicyImageCallback(every=1)
    painter.init_callback(model)
    info = model.last_info
    thetas = model.strategy.ask(50)
    image = painter.draw(thetas, -np.sum(thetas**2, axis=1), info)
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert image.std() > 10  # not a blank canvas
    three_d = EpisodicTrainer(QuadEnv(dim=3), strategy=CEM, n_rollouts=10, tensorboard_log=str(tmp_path))
    three_d.learn(20, tb_log_name="nd")
    assert IMAGE_TAG not in read_events(tmp_path / "nd_1").Tags()["images"]
