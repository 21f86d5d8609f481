"""Model files of format version 2 written before the trainer kept its saved state in one object.

The files (``tests/data/models_format2``) were written, and ``expected.json`` recorded, by
``python tests/test_format2_files.py --record`` with the code of commit 1cff98f (the recorder then read
the generator as ``model._predict_rng``): REPS with reuse and saved settings that are not the defaults,
DREPS with IPOP restarts, CMA-ES, and REPS on an env with an observation normaliser. Today's code must
load every field exactly, write back the very same ``data.json`` (same keys in the same order, same
values) and arrays, and take the next update to the same numbers.
"""

from __future__ import annotations

import io
import json
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs.wrappers import EpisodicWrapper
from trainers import EpisodicTrainer
from trainers.save_util import read_model_file

DATA = Path(__file__).parent / "data" / "models_format2"
ENV = "dreps_gym/Multimodal2D-v0"
#: Rollouts of the next update after loading (each model's batch).
NEXT = {"reps": 10, "dreps": 10, "cmaes": 6, "normalised": 4}
#: The trainer's saved attributes, as users read them (``model.n_rollouts``, ...).
SAVED = (
    "n_rollouts", "seed", "verbose", "n_envs", "log_policy_mean", "image_interval", "env_kwargs",
    "rollout_backend", "rollout_workers", "env_id", "num_timesteps", "n_updates", "strategy_params",
)  # fmt: skip


def _env(name: str) -> Any:
    """What each model trains on (a fresh env: loading resets it with the saved seed)."""
    return EpisodicWrapper("Pendulum-v1", max_episode_steps=5) if name == "normalised" else ENV


def _build(name: str) -> EpisodicTrainer:
    """The models of the fixture, trained as recorded."""
    if name == "reps":
        model = EpisodicTrainer(
            ENV, strategy="reps", n_rollouts=10, seed=3, n_reuse=20, image_interval=4,
            log_policy_mean=False, env_kwargs={"n_optima": 5}, epsilon=0.7,
        )  # fmt: skip
    elif name == "dreps":
        model = EpisodicTrainer(ENV, strategy="dreps", n_rollouts=10, seed=5, restarts=2, n_reuse=10)
    elif name == "cmaes":
        model = EpisodicTrainer(ENV, strategy="cmaes", seed=7, init_std=0.5)
    else:
        model = EpisodicTrainer(_env(name), strategy="reps", n_rollouts=4, seed=0)
    return model.learn(30)


def _data_json(path: Path | io.BytesIO) -> str:
    with zipfile.ZipFile(path) as archive:
        return archive.read("data.json").decode("utf-8")


def _saved_text(model: EpisodicTrainer) -> str:
    buffer = io.BytesIO()
    model.save(buffer)
    return _data_json(buffer)


def _loaded(model: EpisodicTrainer) -> dict[str, Any]:
    """The saved attributes of a loaded model, as JSON values."""
    loaded = {key: getattr(model, key) for key in SAVED}
    loaded["init_mean"], loaded["init_std"] = model.init_mean.tolist(), model.init_std.tolist()
    loaded["predict_rng"] = model.state.predict_rng.bit_generator.state
    return loaded


def _next_update(model: EpisodicTrainer, name: str) -> dict[str, Any]:
    model.learn(NEXT[name], reset_num_timesteps=False)
    after = json.loads(_saved_text(model))
    return {
        "mean": model.strategy.mean.tolist(),
        "cov": model.strategy.cov.tolist(),
        "num_timesteps": model.num_timesteps,
        "n_updates": model.n_updates,
        "sample": model.predict(None)[0].tolist(),
        "data_without_strategy_state": {**after, "strategy": {**after["strategy"], "state": None}},
    }


@pytest.fixture(params=sorted(NEXT))
def name(request: pytest.FixtureRequest) -> str:
    if request.param == "cmaes":
        pytest.importorskip("cma")
    return str(request.param)


def _load(name: str) -> EpisodicTrainer:
    return EpisodicTrainer.load(DATA / f"{name}.zip", env=_env(name))


EXPECTED = json.loads((DATA / "expected.json").read_text(encoding="utf-8")) if DATA.is_dir() else {}


def test_an_earlier_file_loads_every_field_as_recorded(name: str) -> None:
    assert _loaded(_load(name)) == EXPECTED[name]["loaded"]


def test_saving_a_loaded_earlier_file_writes_the_same_data(name: str) -> None:
    """The same ``data.json`` text (keys, order, values) and the same arrays, normaliser included. One
    value is upgraded on purpose: a restarting strategy's stop reason, saved as a string (``""`` while
    it ran) before every strategy's stop became a dict of reasons, is written back as that dict."""
    buffer = io.BytesIO()
    _load(name).save(buffer)
    earlier = _data_json(DATA / f"{name}.zip")
    assert _data_json(buffer) == earlier.replace('"stop": ""', '"stop": {}')
    again, before = read_model_file(buffer)[1], read_model_file(DATA / f"{name}.zip")[1]
    assert list(again) == list(before)
    for key, value in before.items():
        assert again[key].dtype == value.dtype, key
        np.testing.assert_array_equal(again[key], value, err_msg=key)


def test_an_earlier_file_takes_the_recorded_next_update(name: str) -> None:
    expected, got = EXPECTED[name]["next"], _next_update(_load(name), name)
    for key in ("num_timesteps", "n_updates", "data_without_strategy_state"):
        assert got[key] == expected[key], key
    saved = json.loads(_data_json(DATA / f"{name}.zip"))
    assert list(got["data_without_strategy_state"]) == list(saved)  # the keys in the same order
    for key in ("mean", "cov", "sample"):  # to the last bits on this machine; 1e-12 leaves room for BLAS
        np.testing.assert_allclose(got[key], expected[key], rtol=0, atol=1e-12, err_msg=key)


def record() -> None:
    """Write the files and ``expected.json`` (run once, with the code the files must stay readable by)."""
    DATA.mkdir(parents=True, exist_ok=True)
    expected: dict[str, Any] = {}
    for name in NEXT:
        _build(name).save(DATA / f"{name}.zip")
        model = EpisodicTrainer.load(DATA / f"{name}.zip", env=_env(name))
        expected[name] = {"loaded": _loaded(model), "next": _next_update(model, name)}
    text = json.dumps(expected, indent=1, sort_keys=True)
    (DATA / "expected.json").write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    record()
