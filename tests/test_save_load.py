"""save/load: identical predictions, exact resumption of a split run, clear errors for bad files."""

from __future__ import annotations

import io
import json
import pickle
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hostile_models import members_of, with_arrays, with_data, write_zip
from test_trainer import CEM, MULTIMODAL, QuadEnv

from trainers import DREPS, NDREPS, REPS, EpisodicTrainer
from trainers.trainer import FORMAT_NAME, FORMAT_VERSION, read_model_file


def updates_of(model: EpisodicTrainer, total: int, **learn_kwargs: object) -> list[np.ndarray]:
    """Run ``learn`` and return the thetas of every update (what the strategy asked)."""
    asked: list[np.ndarray] = []
    ask = model.strategy.ask

    def recording_ask(n: int) -> np.ndarray:
        asked.append(ask(n))
        return asked[-1]

    model.strategy.ask = recording_ask
    try:
        model.learn(total, **learn_kwargs)
    finally:
        del model.strategy.ask
    return asked


def test_save_load_predict_identical(tmp_path: Path) -> None:
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=40, seed=0, epsilon=0.4, n_reuse=80).learn(120)
    model.save(tmp_path / "model")  # ".zip" is appended, as in SB3
    restored = DREPS.load(tmp_path / "model.zip", env=gym.make(MULTIMODAL))
    obs = np.zeros((4, 1), dtype=np.float32)
    np.testing.assert_array_equal(
        restored.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    np.testing.assert_array_equal(restored.predict(obs)[0], model.predict(obs)[0])  # same sampling state
    assert restored.num_timesteps == 120 and restored.n_updates == 3
    assert restored.strategy.params == model.strategy.params
    assert restored.n_rollouts == 40 and restored.seed == 0
    without_env = EpisodicTrainer.load(tmp_path / "model.zip")
    np.testing.assert_array_equal(without_env.predict(None, deterministic=True)[0], model.strategy.mean)
    with pytest.raises(ValueError, match="has no env"):
        without_env.learn(40)


@pytest.mark.parametrize("cls", [REPS, NDREPS, DREPS])
def test_split_run_equals_one_run(cls: type[EpisodicTrainer], tmp_path: Path) -> None:
    n, kwargs = 100, {"seed": 11, "epsilon": 0.5, "n_reuse": 400}
    whole = cls(gym.make(MULTIMODAL), n_rollouts=n, **kwargs)
    asked_whole = updates_of(whole, 8 * n)
    first = cls(gym.make(MULTIMODAL), n_rollouts=n, **kwargs)
    asked_first = updates_of(first, 4 * n)
    first.save(tmp_path / "half.zip")
    second = cls.load(tmp_path / "half.zip", env=gym.make(MULTIMODAL))
    asked_second = updates_of(second, 4 * n, reset_num_timesteps=False)
    assert second.num_timesteps == whole.num_timesteps == 8 * n and second.n_updates == 8
    for a, b in zip(asked_whole, asked_first + asked_second, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)
    np.testing.assert_allclose(second.strategy.mean, whole.strategy.mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(second.strategy.cov, whole.strategy.cov, rtol=0, atol=1e-10)


def test_split_run_equals_one_run_for_cmaes(tmp_path: Path) -> None:
    pytest.importorskip("cma")
    env = gym.make(MULTIMODAL)
    whole = EpisodicTrainer(env, strategy="cmaes", n_rollouts=20, seed=5, popsize=20).learn(8 * 20)
    half = EpisodicTrainer(env, strategy="cmaes", n_rollouts=20, seed=5, popsize=20).learn(4 * 20)
    half.save(tmp_path / "cma.zip")
    resumed = EpisodicTrainer.load(tmp_path / "cma.zip", env=env).learn(4 * 20, reset_num_timesteps=False)
    np.testing.assert_allclose(resumed.strategy.mean, whole.strategy.mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.strategy.cov, whole.strategy.cov, rtol=0, atol=1e-10)
    with zipfile.ZipFile(tmp_path / "cma.zip") as archive:
        assert b"pickle" not in archive.read("arrays.npz")  # plain arrays, no pickled pycma object


def test_custom_strategy_class_round_trips(tmp_path: Path) -> None:
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=20, seed=0, elite_frac=0.25).learn(60)
    model.save(tmp_path / "cem.zip")
    restored = EpisodicTrainer.load(tmp_path / "cem.zip", env=QuadEnv())
    assert isinstance(restored.strategy, CEM) and restored.strategy.elite_frac == 0.25
    np.testing.assert_array_equal(restored.strategy.mean, model.strategy.mean)
    np.testing.assert_array_equal(restored.strategy.ask(3), model.strategy.ask(3))


def test_model_trained_in_subprocesses_loads_onto_a_plain_env(tmp_path: Path) -> None:
    model = EpisodicTrainer(MULTIMODAL, strategy="reps", n_rollouts=10, seed=0, n_envs=2)
    try:
        model.learn(20).save(tmp_path / "parallel.zip")
    finally:
        model.get_env().close()
    restored = EpisodicTrainer.load(tmp_path / "parallel.zip", env=gym.make(MULTIMODAL))
    assert restored.n_envs == 1 and restored._batch_env is not None
    restored.learn(10, reset_num_timesteps=False)
    assert restored.num_timesteps == 30


def test_load_overrides_and_wrong_class(tmp_path: Path) -> None:
    REPS(QuadEnv(), n_rollouts=10, seed=0).learn(10).save(tmp_path / "reps.zip")
    with pytest.raises(ValueError, match="holds a 'reps' model"):
        DREPS.load(tmp_path / "reps.zip")
    loaded = EpisodicTrainer.load(tmp_path / "reps.zip", env=QuadEnv(), verbose=1)
    assert loaded.strategy.name == "reps" and loaded.verbose == 1


# ---------------------------------------------------------------------------------------------- bad files
@pytest.fixture
def saved(tmp_path: Path) -> Path:
    path = tmp_path / "good.zip"
    EpisodicTrainer(QuadEnv(), strategy="reps", n_rollouts=10, seed=0).learn(20).save(path)
    return path


def rewrite(source: Path, target: Path, replace: dict[str, bytes | None]) -> Path:
    """Copy a model zip, replacing (bytes) or dropping (None) members."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w") as dst:
        for name in src.namelist():
            if name in replace:
                if replace[name] is not None:
                    dst.writestr(name, replace[name])
            else:
                dst.writestr(name, src.read(name))
    return target


def test_not_a_zip_is_rejected(tmp_path: Path) -> None:
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"this is not a model" * 10)
    with pytest.raises(ValueError, match="not a dreps-gym model file \\(not a zip archive\\)"):
        EpisodicTrainer.load(junk)
    with pytest.raises(FileNotFoundError, match="no model file"):
        EpisodicTrainer.load(tmp_path / "missing.zip")


def test_foreign_zip_is_rejected(tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.zip"
    with zipfile.ZipFile(foreign, "w") as archive:
        archive.writestr("data", "{}")  # an SB3 model has data, pytorch_variables.pth, ...
        archive.writestr("policy.pth", b"\x00")
    with pytest.raises(ValueError, match=r"missing data\.json, arrays\.npz, version\.txt"):
        EpisodicTrainer.load(foreign)


def test_wrong_format_or_version_is_rejected(saved: Path, tmp_path: Path) -> None:
    other = rewrite(saved, tmp_path / "other.zip", {"version.txt": b"someone-else 1\n"})
    with pytest.raises(ValueError, match="not a dreps-gym model file"):
        EpisodicTrainer.load(other)
    newer = rewrite(
        saved, tmp_path / "newer.zip", {"version.txt": f"{FORMAT_NAME} {FORMAT_VERSION + 1}\n".encode()}
    )
    with pytest.raises(
        ValueError, match=f"format version {FORMAT_VERSION + 1}; this dreps-gym reads version"
    ):
        EpisodicTrainer.load(newer)


def test_corrupted_members_are_rejected(saved: Path, tmp_path: Path) -> None:
    broken_json = rewrite(saved, tmp_path / "json.zip", {"data.json": b"{not json"})
    with pytest.raises(ValueError, match="corrupted"):
        EpisodicTrainer.load(broken_json)
    data = json.loads(zipfile.ZipFile(saved).read("data.json"))
    del data["num_timesteps"]
    incomplete = rewrite(saved, tmp_path / "incomplete.zip", {"data.json": json.dumps(data).encode()})
    with pytest.raises(ValueError, match="lacks 'num_timesteps'"):
        read_model_file(incomplete)
    bad_npz = rewrite(saved, tmp_path / "npz.zip", {"arrays.npz": b"garbage"})
    with pytest.raises(ValueError, match="corrupted"):
        EpisodicTrainer.load(bad_npz)


def test_truncated_file_is_rejected(saved: Path, tmp_path: Path) -> None:
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes(saved.read_bytes()[: saved.stat().st_size // 2])
    with pytest.raises(ValueError, match=r"not a zip archive|corrupted"):
        EpisodicTrainer.load(truncated)


def test_flipped_bytes_are_caught_by_the_zip_checksum(saved: Path, tmp_path: Path) -> None:
    raw = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as archive:
        info = archive.getinfo("data.json")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    raw[start + 5] ^= 0xFF
    flipped = tmp_path / "flipped.zip"
    flipped.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="corrupted"):
        EpisodicTrainer.load(flipped)


# --------------------------------------------------------------------------------------------- files are data
class _MarkerPayload:
    """Unpickling this creates a marker file: proof that a loader ran code from the file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


def _pickle_npz(marker: Path, **plain: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **plain, payload=np.array([_MarkerPayload(marker)], dtype=object))
    return buffer.getvalue()


def test_a_model_file_never_runs_code(saved: Path, tmp_path: Path) -> None:
    """Object arrays and an old-style pickled CMA-ES state are refused, unrun."""
    marker = tmp_path / "pwned"
    with zipfile.ZipFile(saved) as archive:
        arrays = dict(np.load(io.BytesIO(archive.read("arrays.npz"))))
    crafted = rewrite(saved, tmp_path / "object.zip", {"arrays.npz": _pickle_npz(marker, **arrays)})
    with pytest.raises(ValueError, match=r"arrays\.npz.*(pickle|Object arrays)"):
        EpisodicTrainer.load(crafted)
    blob = np.frombuffer(pickle.dumps(_MarkerPayload(marker)), dtype=np.uint8)
    model = EpisodicTrainer(QuadEnv(), strategy="cmaes", n_rollouts=6, seed=0).learn(12)
    model.save(tmp_path / "cma.zip")
    with zipfile.ZipFile(tmp_path / "cma.zip") as archive:
        cma_arrays = dict(np.load(io.BytesIO(archive.read("arrays.npz"))))
    cma_arrays["strategy.cma_pickle"] = blob  # what format-1 files held, and CMAES.set_state unpickled
    buffer = io.BytesIO()
    np.savez(buffer, **cma_arrays)
    old_style = rewrite(tmp_path / "cma.zip", tmp_path / "old.zip", {"arrays.npz": buffer.getvalue()})
    with pytest.raises(
        ValueError, match=r"old\.zip: strategy\.state: .*unexpected array\(s\) \['cma_pickle'\]"
    ):
        EpisodicTrainer.load(old_style)
    assert not marker.exists()


def _edited(saved: Path, target: Path, data_edit: object = None, **array_edits: object) -> Path:
    """Copy ``saved`` with data.json changed by ``data_edit(data)`` and arrays replaced/dropped (None)."""
    members = members_of(saved)
    if callable(data_edit):
        members = with_data(members, data_edit)
    return write_zip(target, with_arrays(members, **array_edits))


def _set(path: tuple[str, ...], value: object) -> object:
    def edit(data: dict) -> None:
        for key in path[:-1]:
            data = data[key]
        data[path[-1]] = value

    return edit


@pytest.mark.parametrize(
    ("data_edit", "array_edits", "message"),
    [
        (_set(("num_timesteps",), -5), {}, "num_timesteps must be an integer >= 0, got -5"),
        (_set(("n_updates",), "three"), {}, "n_updates must be an integer >= 0"),
        (
            _set(("hyperparameters", "n_rollouts"), "ten"),
            {},
            "hyperparameters: n_rollouts must be an integer",
        ),
        (_set(("hyperparameters",), [1, 2]), {}, "hyperparameters must be a mapping"),
        (_set(("strategy", "params", "epsilon"), -1.0), {}, "hyperparameters: .*epsilon"),
        (_set(("strategy", "params"), None), {}, "strategy.params is missing"),
        (_set(("strategy", "state", "rng"), {"state": 1}), {}, "strategy.state"),
        (_set(("predict_rng",), "x"), {}, "predict_rng"),
        (None, {"strategy__cov": None}, "arrays.npz lacks 'strategy.cov'"),
        (None, {"strategy__mean": np.zeros(3)}, r"strategy.mean has shape \(3,\), expected \(2,\)"),
        (None, {"strategy__cov": np.eye(3)}, r"strategy.cov has shape \(3, 3\)"),
        (None, {"strategy__cov": np.full((2, 2), np.nan)}, "strategy.cov holds NaN or inf"),
        (
            None,
            {"strategy__cov": np.array([[1.0, 2.0], [2.0, 1.0]])},
            "strategy.cov is not positive definite",
        ),
        (None, {"strategy__cov": np.array([[1.0, 0.5], [0.0, 1.0]])}, "strategy.cov is not symmetric"),
        (None, {"strategy__buffer_thetas": np.zeros((4, 3))}, r"strategy.buffer_thetas has shape \(4, 3\)"),
        (None, {"strategy__buffer_batch": np.array(["a", "b"])}, "strategy.buffer_batch: must be a numeric"),
        (None, {"init_std": np.array([np.inf, 1.0])}, "init_std holds NaN or inf"),
    ],
)
def test_hand_edited_internals_name_the_file_and_the_field(
    saved: Path, tmp_path: Path, data_edit: object, array_edits: dict, message: str
) -> None:
    edited = _edited(saved, tmp_path / "edited.zip", data_edit, **array_edits)
    with pytest.raises(ValueError, match=rf"edited\.zip.*{message}"):
        EpisodicTrainer.load(edited, env=QuadEnv())


def test_loading_into_another_strategy_is_refused(tmp_path: Path) -> None:
    DREPS(QuadEnv(), n_rollouts=20, seed=0).learn(20).save(tmp_path / "dreps.zip")
    with pytest.raises(ValueError, match=r"holds a 'dreps' model .*strategy='reps' cannot load it"):
        EpisodicTrainer.load(tmp_path / "dreps.zip", strategy="reps")
    with pytest.raises(ValueError, match=r"strategy=<class .*CEM'> cannot load it"):
        EpisodicTrainer.load(tmp_path / "dreps.zip", strategy=CEM)
    same = EpisodicTrainer.load(tmp_path / "dreps.zip", strategy="DREPS")
    assert same.strategy.name == "dreps"


def test_unsupported_zip_compression_is_a_value_error(saved: Path, tmp_path: Path) -> None:
    raw = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as archive:
        infos = archive.infolist()
    central = raw.rfind(b"PK\x01\x02", 0, len(raw))  # patch the method (98: PPMd) everywhere it is stored
    for info in infos:
        raw[info.header_offset + 8 : info.header_offset + 10] = (98).to_bytes(2, "little")
    position = raw.find(b"PK\x01\x02")
    while position != -1 and position <= central:
        raw[position + 10 : position + 12] = (98).to_bytes(2, "little")
        position = raw.find(b"PK\x01\x02", position + 4)
    patched = tmp_path / "ppmd.zip"
    patched.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=r"ppmd\.zip: data\.json: compression method 98 is not supported"):
        EpisodicTrainer.load(patched)


def test_saved_env_id_and_file_objects(tmp_path: Path) -> None:
    model = EpisodicTrainer(MULTIMODAL, strategy="reps", n_rollouts=10, seed=0).learn(10)
    assert model.env_id == MULTIMODAL
    buffer = io.BytesIO()
    model.save(buffer)
    restored = EpisodicTrainer.load(io.BytesIO(buffer.getvalue()))
    assert restored.env_id == MULTIMODAL and restored.env_kwargs == {}
    data, _ = read_model_file(io.BytesIO(buffer.getvalue()))
    assert data["env_id"] == MULTIMODAL


def test_a_saved_class_name_never_imports_a_module(saved: Path, tmp_path: Path) -> None:
    """``strategy.class`` is only looked up among imported modules: importing would run the module."""
    assert "this" not in sys.modules  # importing ``this`` prints the Zen of Python: a visible side effect

    def edit(data: dict) -> None:
        data["strategy"].update(name="custom", **{"class": "this:Strategy"})

    edited = _edited(saved, tmp_path / "import.zip", edit)
    with pytest.raises(ValueError, match=r"import\.zip: strategy\.class: this:Strategy is not a strategy"):
        EpisodicTrainer.load(edited)
    assert "this" not in sys.modules
