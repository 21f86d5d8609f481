"""What a model file may decide, and what ``save`` writes.

A file hands the trainer numbers, strings and arrays; each must lie in a documented range
(``docs/guarantees.md``), checked at load, so that a file either is refused with one ``ValueError``
naming the field or loads into a model that learns, saves and loads again. ``save`` never writes what
``load`` refuses, and replaces its target atomically. Files that loaded and then broke in
``learn``/``save``/``load`` are regression tests here, each at the field that broke.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hostile_models import ENV, members_of, setter, with_arrays, with_data, zip_bytes

from envs.wrappers import EpisodicWrapper
from trainers import EpisodicTrainer
from trainers.strategies import make_strategy

STATE = ("strategy", "state")
PARAMS = ("strategy", "params")
CMA_VALUES = ("strategy", "state", "cma", "values")


def _saved(folder: Path, name: str, **kwargs: Any) -> Path:
    path = folder / f"{name}.zip"
    model = EpisodicTrainer(ENV, seed=0, **kwargs)
    model.learn(3 * model.rollouts_per_update).save(path)
    model.env.close()
    return path


@pytest.fixture(scope="module")
def bases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bases")
    return {
        "dreps": _saved(folder, "dreps", strategy="dreps", n_rollouts=10),
        "cmaes": _saved(folder, "cmaes", strategy="cmaes"),
    }


def _edited(base: Path, target: Path, edit: Callable[[dict[str, bytes]], dict[str, bytes]]) -> Path:
    target.write_bytes(zip_bytes(edit(members_of(base))))
    return target


# ---------------------------------------------------------------------------------------------- paths
def test_strategy_params_never_choose_the_tensorboard_folder(bases: dict[str, Path], tmp_path: Path) -> None:
    """A ``tensorboard_log`` among the strategy's parameters became the trainer's log folder."""
    escaped = tmp_path / "inner" / ".." / "escaped"
    edit = setter(*PARAMS, "tensorboard_log", value=str(escaped))
    path = _edited(bases["dreps"], tmp_path / "edited.zip", lambda m: with_data(m, edit))
    with pytest.raises(
        ValueError, match=r"edited\.zip: strategy\.params\.tensorboard_log: a trainer setting"
    ):
        EpisodicTrainer.load(path, env=ENV)
    for key in ("env", "seed", "n_envs", "rollout_backend"):  # every trainer keyword, not only the path
        edit = setter(*PARAMS, key, value=1)
        other = _edited(bases["dreps"], tmp_path / f"{key}.zip", lambda m, e=edit: with_data(m, e))
        with pytest.raises(ValueError, match=rf"strategy\.params\.{key}: a trainer setting"):
            EpisodicTrainer.load(other, env=ENV)
    assert not (tmp_path / "escaped").exists()


def test_hyperparameters_are_only_the_saved_settings(bases: dict[str, Path], tmp_path: Path) -> None:
    edit = setter("hyperparameters", "init_std", value=[1e-300, 1e-300])
    path = _edited(bases["dreps"], tmp_path / "edited.zip", lambda m: with_data(m, edit))
    with pytest.raises(ValueError, match=r"hyperparameters\.init_std: not a saved trainer setting"):
        EpisodicTrainer.load(path, env=ENV)


# ---------------------------------------------------------------------------------------------- pycma
@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"CMA_mu": 100_000_000}, r"cma_options\.CMA_mu: must be an integer in \[1, 100000\]"),
        ({"CMA_mu": 1000}, r"cma_options\.CMA_mu: 1,000 parents exceed the population of 6"),
        ({"CMA_mu": 0}, r"cma_options\.CMA_mu: must be an integer"),
        ({"popsize_factor": 1e9}, r"cma_options\.popsize_factor: must be a number in \[1, 100\]"),
        ({"tolfun": -1.0}, r"cma_options\.tolfun: must be a number in \[0, 1e\+300\]"),
        ({"tolx": float("nan")}, r"cma_options\.tolx: must be a number"),
        ({"maxiter": 0}, r"cma_options\.maxiter: must be a number in \[1, inf\]"),
        ({"CMA_active": 2}, r"cma_options\.CMA_active: must be true or false"),
        ({"CMA_diagonal": 2.5}, r"cma_options\.CMA_diagonal: must be a bool or an integer"),
        ({"verb_log": 1}, r"cma_options\.verb_log: not an option a model may carry"),
        ({"bounds": [0, 1]}, r"cma_options\.bounds: not an option a model may carry"),
    ],
)
def test_numeric_pycma_options_are_bounded_before_pycma_sees_them(
    options: dict[str, Any], message: str, bases: dict[str, Path], tmp_path: Path
) -> None:
    """``CMA_mu: 10**8`` ran past 25 s inside pycma; ``CMA_mu: 1000`` passed and failed at the first tell."""
    start = time.perf_counter()
    with pytest.raises(ValueError, match=message):
        make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0, cma_options=options)
    edit = setter(*PARAMS, "cma_options", value=options)
    path = _edited(bases["cmaes"], tmp_path / "edited.zip", lambda m: with_data(m, edit))
    with pytest.raises(ValueError, match=rf"edited\.zip: .*{message}"):
        EpisodicTrainer.load(path, env=ENV)
    assert time.perf_counter() - start < 5.0


def test_the_grown_population_is_bounded_before_pycma_sees_it() -> None:
    with pytest.raises(ValueError, match=r"cma_options\.popsize_factor: a population of 200,000; at most"):
        make_strategy("cmaes", np.zeros(2), np.eye(2), popsize=2000, cma_options={"popsize_factor": 100})


def test_pycma_options_within_their_ranges_train() -> None:
    options = {"CMA_mu": 6, "CMA_active": False, "tolfun": 1e-3, "popsize_factor": 2, "CMA_diagonal": True}
    strategy = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0, cma_options=options)
    assert strategy.batch_size == 12
    for _ in range(3):
        thetas = strategy.ask()
        strategy.tell(thetas, -np.sum(thetas**2, axis=1))
    assert np.all(np.isfinite(strategy.mean))


# ---------------------------------------------------------------------------------------------- broke later
@pytest.mark.parametrize(
    ("base", "edit", "message"),
    [
        (
            "dreps",
            setter(*PARAMS, "max_backtracks", value=2**63),
            r"max_backtracks must be an integer in \[0, 64\]",
        ),
        ("dreps", setter(*PARAMS, "rho", value=1e308), r"rho must be a number in \(0, 1e\+06\]"),
        ("dreps", setter(*PARAMS, "tau", value=5e-324), r"tau must be a number in \[1e-12, 1e\+12\]"),
        ("dreps", setter(*PARAMS, "epsilon", value=1e154), r"epsilon must be a number in \(0, 1000\]"),
        ("dreps", setter(*PARAMS, "chi", value=1e308), r"chi must be a number in \[0, 1000\]"),
        ("cmaes", setter(*CMA_VALUES, "c1_dynamic", value="x"), r"cma\.c1_dynamic: a string where pycma"),
        ("cmaes", setter(*CMA_VALUES, "adapt_sigma.cs", value=2**63), r"cma\.adapt_sigma\.cs: integers lie"),
        ("cmaes", setter(*CMA_VALUES, "countiter", value=2**60), r"cma\.countiter: integers lie within"),
        ("cmaes", setter(*CMA_VALUES, "fit.hist", value=[1.0, float("nan")]), r"cma\.fit\.hist is NaN"),
        ("cmaes", setter(*CMA_VALUES, "c1_dynamic", value=1), r"cma\.c1_dynamic: pycma's hook holds None"),
        ("cmaes", setter(*CMA_VALUES, "fit.hist", value=["x"]), r"cma\.fit\.hist: a string where pycma"),
        ("cmaes", setter(*CMA_VALUES, "adapt_sigma.damps", value=0), r"adapt_sigma\.damps: 0\.0, but pycma"),
        ("cmaes", setter(*CMA_VALUES, "sp.weights", value=[9.0] * 6), r"sp\.weights: pycma's recombination"),
        ("dreps", setter("num_timesteps", value=10**99), r"num_timesteps is at most 2\*\*53"),
        ("dreps", setter("n_updates", value=2**53 + 1), r"n_updates is at most 2\*\*53"),
        (
            "dreps",
            setter(*STATE, "n_updates", value=10**19),
            r"strategy\.state: n_updates must be an integer in",
        ),
        (
            "dreps",
            setter(*STATE, "n_updates", value=1e19),
            r"strategy\.state: n_updates must be an integer in",
        ),
    ],
)
def test_files_that_loaded_and_then_broke_are_refused_at_load(
    base: str, edit: Callable[[dict[str, Any]], None], message: str, bases: dict[str, Path], tmp_path: Path
) -> None:
    path = _edited(bases[base], tmp_path / "edited.zip", lambda m: with_data(m, edit))
    with pytest.raises(ValueError, match=rf"edited\.zip: .*{message}"):
        EpisodicTrainer.load(path, env=ENV)


def _normalised_env() -> EpisodicWrapper:
    return EpisodicWrapper("Pendulum-v1", max_episode_steps=5)


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        (
            {"env.normalizer.count": np.array(1e308)},
            r"count must be a whole number of observations in \[0, 2\*\*53\]",
        ),
        ({"env.normalizer.count": np.array(2.5)}, r"count must be a whole number"),
        ({"env.normalizer.m2": np.full(3, 1e308)}, r"m2 at most count \* 2\*\*804"),
    ],
)
def test_a_normaliser_past_its_range_is_refused(
    arrays: dict[str, np.ndarray], message: str, tmp_path: Path
) -> None:
    """``count = 1e308`` loaded; the next learn made the spread infinite, save wrote it, load refused it."""
    path = tmp_path / "model.zip"
    model = EpisodicTrainer(_normalised_env(), strategy="reps", n_rollouts=4, seed=0).learn(8)
    model.save(path)
    edits = {key.replace(".", "__"): value for key, value in arrays.items()}
    edited = _edited(path, tmp_path / "edited.zip", lambda m: with_arrays(m, **edits))
    with pytest.raises(ValueError, match=rf"edited\.zip: env\.normalizer: .*{message}"):
        EpisodicTrainer.load(edited, env=_normalised_env())
    restored = EpisodicTrainer.load(path, env=_normalised_env()).learn(8, reset_num_timesteps=False)
    restored.save(tmp_path / "again.zip")
    EpisodicTrainer.load(tmp_path / "again.zip", env=_normalised_env())


def test_save_never_writes_what_load_refuses(bases: dict[str, Path], tmp_path: Path) -> None:
    """A counter at the bound: ``learn`` refuses to pass it, and ``save`` refuses a model past it."""
    edit = setter("num_timesteps", value=2**53 - 5)
    path = _edited(bases["dreps"], tmp_path / "edited.zip", lambda m: with_data(m, edit))
    model = EpisodicTrainer.load(path, env=ENV)
    with pytest.raises(ValueError, match=r"total_timesteps: .* passes 2\*\*53 rollouts"):
        model.learn(10, reset_num_timesteps=False)
    model.num_timesteps = 2**53 + 1  # past the bound by hand: not written
    target = tmp_path / "past.zip"
    with pytest.raises(ValueError, match=r"cannot save: data\.json: num_timesteps is at most 2\*\*53"):
        model.save(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["edited.zip"]


def test_an_npy_header_with_an_unclosed_bracket_is_one_value_error(
    bases: dict[str, Path], tmp_path: Path
) -> None:
    from hostile_models import npy_raw, npy_text_header, npz_members

    header = npy_text_header("{'descr': '<f8', 'fortran_order': False, 'shape': (2,", b"\0" * 16)

    def edit(members: dict[str, bytes]) -> dict[str, bytes]:
        from hostile_models import arrays_of

        raw = npy_raw(arrays_of(members))
        return {**members, "arrays.npz": npz_members({**raw, "strategy.mean": header})}

    path = _edited(bases["dreps"], tmp_path / "edited.zip", edit)
    with pytest.raises(ValueError, match=r"edited\.zip: arrays\.npz: strategy\.mean: bad \.npy header"):
        EpisodicTrainer.load(path, env=ENV)


# ---------------------------------------------------------------------------------------------- saving
def test_save_replaces_the_file_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``save`` truncated its target in place: a kill mid-write left a 0- or 692-byte file."""
    path = tmp_path / "model.zip"
    model = EpisodicTrainer(ENV, strategy="reps", n_rollouts=10, seed=0).learn(10)
    model.save(path)
    first = path.stat().st_ino
    model.learn(10, reset_num_timesteps=False).save(path)
    assert path.stat().st_ino != first  # a new file renamed over the old one
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # created as open() creates files, not 0o600
    before = path.read_bytes()

    def fails_halfway() -> str:  # data.json and arrays.npz are written by then
        raise OSError("disk full")

    monkeypatch.setattr("trainers.save_util.system_info_text", fails_halfway)
    model.learn(10, reset_num_timesteps=False)
    with pytest.raises(OSError, match="disk full"):
        model.save(path)
    assert path.read_bytes() == before  # the previous model is whole
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]  # no temporary file left
    assert EpisodicTrainer.load(path, env=ENV).num_timesteps == 20


# ---------------------------------------------------------------------------------------------- logging
def test_continued_learns_write_one_event_file(tmp_path: Path) -> None:
    """Each short ``learn`` opened a new event file (1,500 calls: 1,500 files, +59 MB)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = EpisodicTrainer(ENV, strategy="reps", n_rollouts=5, seed=0, tensorboard_log=str(tmp_path))
    model.learn(5)
    for _ in range(30):
        model.learn(5, reset_num_timesteps=False)
    (events,) = tmp_path.rglob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    steps = [event.step for event in accumulator.Scalars("rollout/ep_rew_mean")]
    assert steps == list(range(5, 160, 5))
    model.learn(5)  # reset_num_timesteps=True: a new run, as in SB3
    assert len(list(tmp_path.rglob("events.out.tfevents.*"))) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reps_1", "reps_2"]


# ---------------------------------------------------------------------------------------------- warnings
@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: _gaussian(np.array([[1.0, 1e308], [-1e308, 1.0]])), "cov must be symmetric"),
        (lambda: _gaussian(np.array([[1.0, 1.7e308], [1.7e308, 1.0]])), "positive definite"),
        (lambda: _cluster(scale=1e307), "overflows float64"),
        (lambda: _cluster(tau=5e-324), "tau must be a number"),
        (lambda: _update(scale=1e200), "too far from the policy"),
        (lambda: _update(epsilon=1e154), "epsilon must be a number"),
        (lambda: _update(chi=1e308), "chi must be a number"),
    ],
)
def test_refused_inputs_are_refused_before_any_arithmetic_warns(
    build: Callable[[], Any], message: str
) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=message):
            build()


def _gaussian(cov: np.ndarray) -> Any:
    from dreps_gym import Gaussian

    return Gaussian(np.zeros(2), cov)


def _batch(scale: float) -> tuple[Any, np.ndarray, np.ndarray]:
    from dreps_gym import Gaussian

    thetas = np.random.default_rng(0).normal(size=(20, 2))
    thetas[3:5] = [[scale, 0.0], [1.1 * scale, 0.0]] if scale > 1.0 else thetas[3:5]  # two far members
    return Gaussian(np.zeros(2), np.eye(2)), thetas, -np.sum(np.minimum(np.abs(thetas), 1e3) ** 2, axis=1)


def _cluster(scale: float = 1.0, tau: float = 0.1) -> Any:
    from dreps_gym import cluster_samples

    policy, thetas, rewards = _batch(scale)
    return cluster_samples(thetas, rewards, policy, 1, 1, 1, tau=tau, selection="fixed", low_shrinkage=0.0)


def _update(scale: float = 1.0, **kwargs: float) -> Any:
    from dreps_gym import update_policy

    policy, thetas, rewards = _batch(scale)
    return update_policy(thetas, rewards, policy, **kwargs)


def test_the_save_folder_holds_only_the_model(tmp_path: Path) -> None:
    """The temporary file is made beside the target and renamed: nothing else is left in the folder."""
    model = EpisodicTrainer(ENV, strategy="reps", n_rollouts=10, seed=0).learn(10)
    model.save(tmp_path / "deep" / "model")  # ".zip" appended, folders made, as before
    assert os.listdir(tmp_path / "deep") == ["model.zip"]
    assert json.loads(members_of(tmp_path / "deep" / "model.zip")["data.json"])["num_timesteps"] == 10
