"""SB3's surface: parameters, seeding, load's keywords, file objects, SB3's callbacks."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes
from test_trainer import QuadEnv

from trainers import DREPS, REPS, EpisodicTrainer


def small(strategy: str = "reps", seed: int = 0, **kwargs: object) -> EpisodicTrainer:
    return EpisodicTrainer(QuadEnv(), strategy=strategy, n_rollouts=10, seed=seed, **kwargs)


def test_get_parameters_is_a_dict_of_arrays_and_set_parameters_round_trips() -> None:
    model = small(n_reuse=20).learn(30)
    params = model.get_parameters()
    assert set(params) == {"policy", "strategy"}
    assert set(params["policy"]) == {"mean", "cov"}
    assert isinstance(params["strategy"].pop("state"), dict)  # the JSON part, like an optimizer's
    assert all(isinstance(v, np.ndarray) for group in params.values() for v in group.values())
    params = model.get_parameters()
    other = small(seed=5, n_reuse=20)
    other.set_parameters(params)
    np.testing.assert_array_equal(other.policy.mean, model.policy.mean)
    np.testing.assert_array_equal(
        other.strategy.get_state()[1]["buffer_thetas"], params["strategy"]["buffer_thetas"]
    )
    params["policy"]["mean"] += 1.0  # a copy: the model is unchanged
    assert not np.array_equal(model.policy.mean, params["policy"]["mean"])


def test_set_parameters_partial_exact_match_and_bad_values() -> None:
    model = small().learn(20)
    with pytest.raises(ValueError, match=r"missing parameter\(s\)"):
        model.set_parameters({"policy": {"mean": np.ones(2)}})
    model.set_parameters({"policy": {"mean": np.ones(2)}}, exact_match=False)
    np.testing.assert_array_equal(model.policy.mean, np.ones(2))
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['policy.weights'\]"):
        model.set_parameters({"policy": {"weights": np.ones(2)}}, exact_match=False)
    before = model.policy.mean.copy()
    with pytest.raises(ValueError, match=r"strategy\.cov is not positive definite"):
        model.set_parameters({"policy": {"cov": -np.eye(2)}}, exact_match=False)
    with pytest.raises(ValueError, match=r"strategy.mean has shape \(3,\)"):
        model.set_parameters({"policy": {"mean": np.ones(3)}}, exact_match=False)
    np.testing.assert_array_equal(model.policy.mean, before)


def test_set_parameters_from_a_model_file(tmp_path: Path) -> None:
    trained = small().learn(40)
    trained.save(tmp_path / "m.zip")
    fresh = small(seed=3)
    fresh.set_parameters(tmp_path / "m.zip", device="cpu")
    np.testing.assert_array_equal(fresh.policy.mean, trained.policy.mean)


def test_cmaes_policy_comes_from_its_state() -> None:
    pytest.importorskip("cma")
    model = small("cmaes").learn(24)
    with pytest.raises(ValueError, match=r"policy\.mean|disagree"):
        model.set_parameters({"policy": {"mean": np.ones(2)}}, exact_match=False)
    other = small("cmaes", seed=9)
    other.set_parameters(model.get_parameters())
    np.testing.assert_array_equal(other.policy.mean, model.policy.mean)


def test_set_random_seed_makes_two_models_draw_alike() -> None:
    a, b = small(seed=0), small(seed=1)
    a.set_random_seed(7)
    b.set_random_seed(7)
    a.learn(40)
    b.learn(40)
    np.testing.assert_array_equal(a.policy.mean, b.policy.mean)
    assert a.seed == 7
    a.set_random_seed(None)  # SB3: nothing happens
    with pytest.raises(ValueError, match="seed"):
        a.set_random_seed(-1)


def test_learn_accepts_an_integral_float_like_sb3() -> None:
    model = small().learn(3e1)
    assert model.num_timesteps == 30
    with pytest.raises(ValueError, match="total_timesteps"):
        small().learn(25.5)


def test_save_and_load_through_file_objects_and_sb3_load_keywords(capsys: pytest.CaptureFixture[str]) -> None:
    model = small().learn(30)
    buffer = io.BytesIO()
    model.save(buffer)
    buffer.seek(0)
    loaded = EpisodicTrainer.load(
        buffer,
        env=QuadEnv(),
        device="cpu",
        custom_objects={"verbose": 1},
        print_system_info=True,
        force_reset=True,
    )
    out = capsys.readouterr().out
    assert "== CURRENT SYSTEM INFO ==" in out and "== SAVED MODEL SYSTEM INFO ==" in out and "Numpy" in out
    assert loaded.verbose == 1 and loaded.num_timesteps == 30
    np.testing.assert_array_equal(loaded.policy.mean, model.policy.mean)
    assert loaded.env_id is None  # QuadEnv has no spec; registered envs keep their id (test_save_load)


def test_stop_on_max_episodes_names_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    model = REPS(QuadEnv(), n_rollouts=10, seed=0)
    model.learn(100, callback=StopTrainingOnMaxEpisodes(max_episodes=15, verbose=1))
    assert model.num_timesteps == 15
    out = capsys.readouterr().out
    assert "reps model reached max_episodes=15" in out and "None model" not in out


@pytest.mark.parametrize("cls", [DREPS, EpisodicTrainer])
def test_sb3_positional_policy_form_gets_a_clear_error(cls: type[EpisodicTrainer]) -> None:
    with pytest.raises(TypeError, match=r"SB3's form with a policy network.*env comes first"):
        cls("MlpPolicy", QuadEnv())
