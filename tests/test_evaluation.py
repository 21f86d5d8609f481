"""The evaluation protocol: the policy mean scored over many episodes on seeds training never draws."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

from envs.evaluation import (
    EVAL_SEED_START,
    Evaluation,
    evaluate_controller,
    evaluate_theta,
    evaluation_seeds,
)
from trainers import EpisodicTrainer
from trainers.callbacks import EvaluationCallback
from trainers.experiments.jobs import CSV_COLUMNS, curve_rows, run_job
from trainers.experiments.zoo import load_table, zoo_config

PENDULUM = {"env_id": "Pendulum-v1", "policy": "linear"}


def _reacher_zero_policy_mean(n_episodes: int = 400) -> tuple[float, float]:
    """The zero action's mean return on plain Gymnasium Reacher-v5, and its standard error."""
    env = gym.make("Reacher-v5")
    returns = []
    for seed in range(10**6, 10**6 + n_episodes):
        env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(np.zeros(2))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns)), float(np.std(returns) / math.sqrt(n_episodes))


def test_update_zero_score_of_the_zero_policy_on_reacher_is_its_true_mean() -> None:
    """One episode of the zero policy is anywhere between -3 and -17; its score must not be."""
    pytest.importorskip("mujoco")
    true_mean, true_se = _reacher_zero_policy_mean()
    for seed in range(4):
        config, _ = zoo_config("Reacher-v5", "dreps", 16)
        result = run_job(config, "dreps", seed, None)
        mean, std, episodes = result.evaluations[0]
        assert episodes == 10
        standard_error = math.hypot(std / math.sqrt(episodes), true_se)
        assert abs(mean - true_mean) < 4 * standard_error, (seed, mean, true_mean, standard_error)


def test_evaluation_seeds_are_disjoint_from_training_nested_and_fixed_by_the_run_seed() -> None:
    ten, hundred = evaluation_seeds(3, 10), evaluation_seeds(3, 100)
    assert np.array_equal(hundred[:10], ten)
    assert np.array_equal(evaluation_seeds(3, 10), ten)
    assert not np.array_equal(evaluation_seeds(4, 10), ten)
    assert np.all(hundred >= EVAL_SEED_START) and np.all(hundred < 2**32)
    assert len(set(hundred.tolist())) == 100
    wrapper = gym.make("dreps_gym/Episodic-v0", **PENDULUM).unwrapped
    wrapper.reset(seed=3)
    training = wrapper.episode_seeds(5000)
    assert training.max() < EVAL_SEED_START
    wrapper.close()
    with pytest.raises(ValueError, match="n_eval_episodes"):
        evaluation_seeds(0, 0)


def _trained(evaluate: bool, seed: int = 1) -> tuple[EpisodicTrainer, EvaluationCallback | None]:
    model = EpisodicTrainer(
        "dreps_gym/Episodic-v0", strategy="dreps", n_rollouts=10, init_std=0.5, seed=seed, env_kwargs=PENDULUM
    )
    callback = EvaluationCallback(eval_freq=20, n_eval_episodes=3) if evaluate else None
    model.learn(60, callback=callback)
    return model, callback


def test_training_is_bit_identical_with_and_without_evaluation() -> None:
    plain, _ = _trained(evaluate=False)
    scored, callback = _trained(evaluate=True)
    assert callback is not None and [t for t, _ in callback.evaluations] == [0, 20, 40, 60]
    assert np.array_equal(plain.strategy.mean, scored.strategy.mean)
    assert np.array_equal(plain.strategy.cov, scored.strategy.cov)
    wrappers = [m._batch_env.unwrapped for m in (plain, scored)]
    states = [w.get_normalizer_state() for w in wrappers]
    assert all(np.array_equal(states[0][k], states[1][k]) for k in states[0])
    assert wrappers[0].np_random.bit_generator.state == wrappers[1].np_random.bit_generator.state


def test_the_normaliser_and_the_random_stream_do_not_move_during_evaluation() -> None:
    model, _ = _trained(evaluate=False)
    wrapper = model._batch_env.unwrapped
    before = wrapper.get_normalizer_state()
    rng_before = wrapper.np_random.bit_generator.state
    result = evaluate_theta(wrapper, model.strategy.mean, 5, 0)
    after = wrapper.get_normalizer_state()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    assert wrapper.np_random.bit_generator.state == rng_before
    assert result.n_episodes == 5 and result.env_steps == 5 * 200
    again = evaluate_theta(wrapper, model.strategy.mean, 5, 0)
    assert np.array_equal(result.returns, again.returns)


def test_a_controller_is_scored_on_the_same_episodes_as_its_theta() -> None:
    """ARS' agent and EvoTorch's network are scored by evaluate_controller: the same seeds and return."""
    from envs.wrappers import policy_controller

    wrapper = gym.make("dreps_gym/Episodic-v0", **PENDULUM).unwrapped
    wrapper.reset(seed=0)
    theta = np.random.default_rng(0).normal(scale=0.3, size=wrapper.param_dim)
    act = policy_controller(wrapper.policy, theta, wrapper.observation_scale())
    assert np.array_equal(
        evaluate_theta(wrapper, theta, 4, 7).returns, evaluate_controller(wrapper, act, 4, 7).returns
    )
    wrapper.close()


def test_interval_is_the_student_t_interval() -> None:
    returns = np.array([1.0, 2.0, 4.0, 7.0])
    low, high = Evaluation(returns, 0).interval()
    half = stats.t.ppf(0.975, 3) * np.std(returns, ddof=1) / 2
    assert low == pytest.approx(returns.mean() - half) and high == pytest.approx(returns.mean() + half)
    assert Evaluation(np.array([3.0]), 0).interval() == (3.0, 3.0)


def test_curves_csv_columns_and_the_final_hundred_episode_score() -> None:
    config, _ = zoo_config("Pendulum-v1", "reps", 40, params={"evaluation": {"every": 20}})
    result = run_job(config, "reps", 0, None)
    rows = [dict(zip(CSV_COLUMNS, row, strict=True)) for row in curve_rows(result)]
    assert [row["eval_episodes"] for row in rows] == ["10", "", "10", "", "100"]
    assert rows[1]["eval_mean"] == rows[1]["eval_std"] == ""
    assert float(rows[-1]["eval_std"]) > 0


def test_evaluation_tags_are_written_to_tensorboard(tmp_path: Path) -> None:
    from test_callbacks import _scalars

    model = EpisodicTrainer(
        "dreps_gym/Episodic-v0", n_rollouts=10, seed=0, env_kwargs=PENDULUM, tensorboard_log=str(tmp_path)
    )
    model.learn(30, callback=EvaluationCallback(eval_freq=10, n_eval_episodes=2), tb_log_name="eval")
    (event_file,) = (tmp_path / "eval_1").glob("events.out.tfevents.*")
    means = _scalars(event_file, "eval/mean_return")
    assert [point.step for point in means] == [0, 10, 20, 30]
    assert len(_scalars(event_file, "eval/std_return")) == 4


def test_evaluation_needs_a_step_env() -> None:
    model = EpisodicTrainer("dreps_gym/Multimodal2D-v0", n_rollouts=10, seed=0)
    with pytest.raises(ValueError, match="step env"):
        model.learn(10, callback=EvaluationCallback(eval_freq=10))
    with pytest.raises(ValueError, match="eval_freq"):
        EvaluationCallback(eval_freq=0)


def test_no_method_trains_on_a_shaped_reward_of_its_own() -> None:
    """Shaping for one method alone (ARS' alive-bonus offset) is not a fair comparison."""
    for env_id, row in load_table().items():
        for section in ("dreps", "ndreps", "reps", "cmaes", "random", "ars"):
            assert "alive_bonus_offset" not in (row.get(section) or {}), env_id


def test_the_evaluate_command_scores_a_model_and_refuses_mistakes_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from trainers.cli import main

    model, _ = _trained(evaluate=False)
    (tmp_path / "run").mkdir()
    model.save(tmp_path / "run" / "model.zip")
    wrapper = model._batch_env.unwrapped
    expected = evaluate_theta(wrapper, model.strategy.mean, 5, 2)
    assert main(["evaluate", str(tmp_path / "run"), "--n-episodes", "5", "--seed", "2"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("Pendulum-v1 (episodic wrapper), policy mean: return ")
    assert f"{expected.mean:.6g} ± {expected.std:.3g} over 5 episodes (95 % interval" in printed
    for argv in (
        ["evaluate", str(tmp_path / "none.zip")],
        ["evaluate", str(tmp_path / "run"), "--n-episodes", "0"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and "dreps-gym: error:" in err
    multimodal = EpisodicTrainer("dreps_gym/Multimodal2D-v0", n_rollouts=10, seed=0)
    multimodal.save(tmp_path / "mm.zip")
    assert main(["evaluate", str(tmp_path / "mm.zip"), "--n-episodes", "3"]) == 0
    assert "over 3 episodes" in capsys.readouterr().out
