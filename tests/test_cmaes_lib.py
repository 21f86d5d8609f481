"""LRA-CMA-ES and sep-CMA-ES of the ``cmaes`` package: ask/tell, seeds, exact continuation, the extra."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("cmaes")

from test_trainer import MULTIMODAL

from trainers import EpisodicTrainer
from trainers.strategies import make_strategy

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("lra-cma", "sep-cma")
ENV_ID = "Pendulum-v1"


def sphere(thetas: np.ndarray) -> np.ndarray:
    return -np.sum(thetas**2, axis=1)


def run(name: str, seed: int, updates: int, **params: object) -> object:
    strategy = make_strategy(name, np.full(5, 3.0), np.eye(5), seed=seed, **params)
    for _ in range(updates):
        thetas = strategy.ask()
        info = strategy.tell(thetas, sphere(thetas))
        assert info["kl"] >= 0.0 and np.isfinite(info["entropy"]) and info["popsize"] == len(thetas)
    return strategy


@pytest.mark.parametrize("name", NAMES)
def test_ask_tell_improves_a_sphere_and_a_seed_fixes_the_run(name: str) -> None:
    strategy = run(name, seed=0, updates=60)
    assert np.linalg.norm(strategy.mean) < 0.1 * np.linalg.norm(np.full(5, 3.0))
    assert strategy.batch_size == 4 + int(3 * np.log(5))  # the cmaes package's default population
    again, other = run(name, seed=0, updates=60), run(name, seed=1, updates=60)
    np.testing.assert_array_equal(strategy.mean, again.mean)
    np.testing.assert_array_equal(strategy.cov, again.cov)
    assert not np.array_equal(strategy.mean, other.mean)


def test_lra_cma_adapts_its_learning_rates_and_sep_cma_stays_diagonal() -> None:
    lra, sep = run("lra-cma", 0, 10), run("sep-cma", 0, 10)
    assert lra._es._lr_adapt and lra._es._eta_mean < 1.0  # the rates moved from their start
    assert np.count_nonzero(sep.cov - np.diag(np.diag(sep.cov))) == 0


@pytest.mark.parametrize("name", NAMES)
def test_state_round_trip_continues_bit_identically(name: str) -> None:
    """Saved between ask and tell (the pending batch and the cached eigendecomposition included)."""
    original = run(name, seed=3, updates=4, popsize=10)
    pending = original.ask(10)
    clone = make_strategy(name, np.full(5, 3.0), np.eye(5), seed=99, popsize=10)
    clone.set_state(*original.get_state())
    for strategy in (original, clone):
        thetas = pending
        for _ in range(8):
            strategy.tell(thetas, sphere(thetas))
            thetas = strategy.ask(10)
    np.testing.assert_array_equal(original.mean, clone.mean)
    np.testing.assert_array_equal(original.cov, clone.cov)
    np.testing.assert_array_equal(original.ask(10), clone.ask(10))


@pytest.mark.parametrize("name", NAMES)
def test_split_training_run_equals_one_run_and_the_file_holds_no_pickle(name: str, tmp_path: Path) -> None:
    env = gym.make(MULTIMODAL)
    whole = EpisodicTrainer(env, strategy=name, seed=5, popsize=12).learn(8 * 12)
    half = EpisodicTrainer(env, strategy=name, seed=5, popsize=12).learn(4 * 12)
    half.save(tmp_path / "model.zip")
    resumed = EpisodicTrainer.load(tmp_path / "model.zip", env=env)
    resumed.learn(4 * 12, reset_num_timesteps=False)
    np.testing.assert_array_equal(resumed.strategy.mean, whole.strategy.mean)
    np.testing.assert_array_equal(resumed.strategy.cov, whole.strategy.cov)
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        assert b"pickle" not in archive.read("arrays.npz")


def test_hand_edited_state_is_refused_naming_the_field() -> None:
    strategy = run("lra-cma", 0, 3)
    data, arrays = strategy.get_state()
    cases = [
        ({**data, "es": {**data["es"], "sigma": -1.0}}, arrays, "es.sigma must be positive"),
        ({**data, "es": {**data["es"], "eta_mean": "1"}}, arrays, "es.eta_mean must be a finite number"),
        (data, {**arrays, "es.C": np.eye(4)}, r"es.C must be finite with shape \(5, 5\)"),
        (data, {**arrays, "es.evil": np.zeros(2)}, r"unexpected array\(s\) \['es.evil'\]"),
        (data, {**arrays, "es.mean": arrays["es.mean"] + 1.0}, "disagree with the saved mean/cov"),
    ]
    for edited, edited_arrays, message in cases:
        fresh = make_strategy("lra-cma", np.full(5, 3.0), np.eye(5), seed=0)
        with pytest.raises(ValueError, match=message):
            fresh.set_state(edited, edited_arrays)
    with pytest.raises(ValueError, match="the saved policy has dimension 5, this one 3"):
        make_strategy("lra-cma", np.zeros(3), np.eye(3), seed=0).set_state(data, arrays)


def test_bad_parameters_and_populations_are_one_clear_error() -> None:
    with pytest.raises(ValueError, match=r"popsize must be an integer in \[4, 100,000\]"):
        make_strategy("lra-cma", np.zeros(2), np.eye(2), popsize=3)  # 3: the package divided by zero
    with pytest.raises(ValueError, match="sep-cma needs at least 2 parameters"):
        make_strategy("sep-cma", np.zeros(1), np.eye(1))  # the package's assert, before
    with pytest.raises(ValueError, match=r"unknown parameter.*'sep-cma': restarts"):
        make_strategy("sep-cma", np.zeros(2), np.eye(2), restarts=2)
    strategy = make_strategy("sep-cma", np.zeros(2), np.eye(2), popsize=6)
    with pytest.raises(ValueError, match="ask"):
        strategy.tell(np.zeros((6, 2)), np.zeros(6))
    with pytest.raises(ValueError, match="populations of 6"):
        strategy.ask(7)


def test_a_missing_cmaes_package_names_the_extra(tmp_path: Path) -> None:
    """With ``cmaes`` unimportable, building the strategy (Python and ``train``) names the install line."""
    blocker = tmp_path / "blocked" / "cmaes"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ModuleNotFoundError(\"no cmaes\", name='cmaes')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(blocker.parent), str(ROOT)])}
    code = (
        "import numpy as np\nfrom trainers.strategies import make_strategy\n"
        "from dreps_gym.extras import MissingExtraError\n"
        "try:\n    make_strategy('sep-cma', np.zeros(2), np.eye(2))\n"
        "except MissingExtraError as err:\n    print(err)\n"
    )
    command = [sys.executable, "-c", code]
    result = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    assert result.stdout.strip() == (
        "the lra-cma and sep-cma strategies (the cmaes package): cmaes is not installed; install it with: "
        'pip install "dreps-gym[cmaes]"'
    ), result.stderr


def test_the_bench_line_up_and_harness_run_them_at_population_n() -> None:
    from trainers.experiments.bench.config import standard_strategies
    from trainers.experiments.bench.running import build_problem, run_one

    specs = standard_strategies(ns=(10,))
    assert specs["lra-cma-N10"] == {"strategy": "lra-cma", "n": 10, "params": {}}
    assert specs["sep-cma-default"] == {"strategy": "sep-cma", "n": "default", "params": {}}
    problem = build_problem({"kind": "function", "function": "sphere", "dim": 2, "init_mean": 3.0})
    for label in ("lra-cma-N10", "sep-cma-N10"):
        record, _ = run_one(problem, specs[label], label, 0, 200)
        assert record.spent == 10 * record.updates > 0  # batches of N = 10
        assert record.hits_mean[0] is not None  # the first target reached


def test_train_env_reads_their_sections_and_compare_runs_them_by_name(tmp_path: Path) -> None:
    from trainers.experiments.commands.compare import chosen_strategies
    from trainers.experiments.zoo import zoo_config

    table = tmp_path / "table.yml"
    table.write_text(f"{ENV_ID}:\n  n_rollouts: 10\n  episodes: 30\n  sep-cma: {{popsize: 6}}\n")
    config, _ = zoo_config(ENV_ID, "sep-cma", table_path=table)
    assert config["strategies"] == {"sep-cma": {"popsize": 6}}
    cfg = {"strategies": {"dreps": {}}}
    assert chosen_strategies(cfg, ["lra-cma", "dreps"], False, ["dreps"]) == ["lra-cma", "dreps"]
    assert cfg["strategies"] == {"dreps": {}, "lra-cma": {}}  # a registered name runs with its defaults
    with pytest.raises(ValueError, match="'cma' is neither in the config"):
        chosen_strategies(cfg, ["cma"], False, ["dreps"])


def test_a_hand_edited_model_file_is_one_error_naming_the_file_and_the_field(tmp_path: Path) -> None:
    from hostile_models import arrays_of, members_of, npz, with_data, write_zip

    env = gym.make(MULTIMODAL)
    path = tmp_path / "model.zip"
    EpisodicTrainer(env, strategy="lra-cma", seed=0).learn(24).save(path)
    members = members_of(path)
    sigma = with_data(members, lambda data: data["strategy"]["state"]["es"].update(sigma=-1.0))
    arrays = arrays_of(members)
    arrays["strategy.es.C"] = np.full_like(arrays["strategy.es.C"], np.nan)
    cases = {
        "sigma.zip": (sigma, r"sigma\.zip.*es\.sigma must be positive"),
        "nan.zip": ({**members, "arrays.npz": npz(arrays)}, r"nan\.zip.*strategy\.es\.C"),
    }
    for name, (edited, message) in cases.items():
        with pytest.raises(ValueError, match=message):
            EpisodicTrainer.load(write_zip(tmp_path / name, edited), env=env)


@pytest.mark.parametrize("name", NAMES)
def test_a_large_population_keeps_the_policy_the_distribution_cmaes_samples(name: str) -> None:
    """At popsize 100 in 4-D one sep-CMA update drove entries of C below zero: the policy must be the
    package's sampling distribution (those entries raised to 1e-8), not C itself."""
    strategy = make_strategy(name, np.zeros(4), np.eye(4), seed=0, popsize=100)
    for _ in range(5):
        thetas = strategy.ask()
        strategy.tell(thetas, sphere(thetas))
    es, sigma = strategy._es, strategy._es._sigma
    if name == "sep-cma":
        assert np.min(es._C) < 0  # the case this test is about
        np.testing.assert_allclose(np.diag(strategy.cov), sigma**2 * es._D**2, rtol=1e-12)
    else:
        np.testing.assert_allclose(strategy.cov, sigma**2 * (es._B * es._D**2) @ es._B.T, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(strategy.cov) > 0)
