"""The trainer's saved state is one object: ``model.state``, exactly what a model file holds of the trainer.

Its fields are declared once (:class:`trainers.state.TrainerState`); the trainer keeps no copy of them,
its public attributes are views of them, and every field goes into a file and comes back from it.
"""

from __future__ import annotations

import io
from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from trainers import EpisodicTrainer
from trainers.persistence import state_record
from trainers.save_util import read_model_file
from trainers.state import SETTINGS, InState, TrainerState

ENV = "dreps_gym/Multimodal2D-v0"
FIELDS = [f.name for f in fields(TrainerState)]


def _unusual() -> EpisodicTrainer:
    """A model whose every saved field differs from what a default model holds."""
    model = EpisodicTrainer(
        ENV, strategy="reps", n_rollouts=7, seed=9, verbose=0, log_policy_mean=False, image_interval=3,
        env_kwargs={"n_optima": 4}, rollout_workers=3, init_mean=[0.5, -0.5], init_std=[0.3, 0.7],
        epsilon=0.6, n_reuse=14,
    ).learn(14)  # fmt: skip
    model.predict(None)  # moves predict's generator on from its seeded start
    return model


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.random.Generator):
        return bool(a.bit_generator.state == b.bit_generator.state)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return bool(a == b)


def test_a_file_holds_every_field_of_the_state_and_nothing_else_of_the_trainer() -> None:
    data, arrays = state_record(_unusual().state)
    assert data["strategy"] == {"params": {"epsilon": 0.6, "n_reuse": 14}}  # as strategy_params
    written = set(data["hyperparameters"]) | set(arrays) | (set(data) - {"hyperparameters", "strategy"})
    assert written | {"strategy_params"} == set(FIELDS) and len(written) == len(FIELDS) - 1
    assert tuple(data["hyperparameters"]) == SETTINGS == tuple(FIELDS[: len(SETTINGS)])  # the file's order


def test_every_field_of_the_state_comes_back_from_a_file() -> None:
    model, buffer = _unusual(), io.BytesIO()
    model.save(buffer)
    restored = EpisodicTrainer.load(buffer, env=ENV)
    assert restored.state.n_updates == 2 and restored.state.env_kwargs == {"n_optima": 4}
    for name in FIELDS:
        assert _same(getattr(restored.state, name), getattr(model.state, name)), name


def test_the_trainer_keeps_no_copy_of_a_saved_field() -> None:
    """Declared once: the trainer's own attributes hold none of the state's fields."""
    model = _unusual()
    assert not set(vars(model)) & set(FIELDS)
    assert isinstance(model.state, TrainerState)


def test_the_public_attributes_are_views_of_the_state() -> None:
    model = _unusual()
    assert isinstance(EpisodicTrainer.__dict__["num_timesteps"], InState)
    for name in ("n_rollouts", "seed", "env_id", "num_timesteps", "init_mean", "strategy_params"):
        assert getattr(model, name) is getattr(model.state, name), name
    assert model.n_updates == model.state.n_updates == 2
    model.num_timesteps = 40  # SB3 code sets it too; the file holds what was set
    buffer = io.BytesIO()
    model.save(buffer)
    assert model.state.num_timesteps == 40 == read_model_file(buffer)[0]["num_timesteps"]


def test_set_random_seed_reseeds_the_state() -> None:
    model = _unusual()
    model.set_random_seed(21)
    fresh = EpisodicTrainer(ENV, strategy="reps", seed=21)
    assert model.seed == model.state.seed == 21
    assert _same(model.state.predict_rng, fresh.state.predict_rng)


@pytest.mark.parametrize("field", ["init_mean", "init_std"])
def test_the_initial_arrays_have_the_env_dimension(field: str) -> None:
    assert getattr(EpisodicTrainer(ENV, strategy="reps").state, field).shape == (2,)
