"""CMA-ES as pycma intends: default population, es.stop() honoured, IPOP restarts, options checked."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("cma")

from trainers import EpisodicTrainer
from trainers.strategies import make_strategy
from trainers.strategies.cmaes import CMAES


def rastrigin_reward(thetas: np.ndarray) -> np.ndarray:
    """Negated Rastrigin, optimum 0 at θ = 0, local optima on the integer grid."""
    return -(10.0 * thetas.shape[1] + np.sum(thetas**2 - 10.0 * np.cos(2.0 * np.pi * thetas), axis=1))


def run_until_stopped(strategy: CMAES, max_updates: int) -> tuple[float, float, dict]:
    """Ask/tell until pycma stops (or the budget ends); the largest |mean| and conditioning seen."""
    worst_mean = worst_cond = 0.0
    info: dict = {}
    for _ in range(max_updates):
        thetas = strategy.ask()
        info = strategy.tell(thetas, rastrigin_reward(thetas))
        worst_mean = max(worst_mean, float(np.abs(strategy.mean).max()))
        worst_cond = max(worst_cond, strategy.condition_number())
        if strategy.stopped:
            break
    return worst_mean, worst_cond, info


@pytest.mark.parametrize(("dim", "expected"), [(2, 6), (5, 8), (10, 10), (20, 12)])
def test_default_population_is_pycmas(dim: int, expected: int) -> None:
    strategy = make_strategy("cmaes", np.zeros(dim), np.eye(dim), seed=0)
    assert strategy.batch_size == expected == 4 + int(3 * math.log(dim))
    assert strategy.ask().shape == (expected, dim)


def test_ask_with_another_n_names_it_and_the_trainer_uses_batch_size() -> None:
    strategy = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0)
    with pytest.raises(ValueError, match=r"n=12: CMA-ES asks for populations of 6"):
        strategy.ask(12)
    from test_trainer import QuadEnv

    model = EpisodicTrainer(QuadEnv(), strategy="cmaes", n_rollouts=50, seed=0).learn(60)
    assert model.rollouts_per_update == 6 and model.num_timesteps == 60 and model.n_updates == 10


def test_rastrigin_stops_as_pycma_intends_on_every_seed() -> None:
    """After tolfun the old strategy kept telling; the mean ran off to 1e9-1e12."""
    for seed in range(20):
        strategy = make_strategy("cmaes", np.full(5, 3.0), 4.0 * np.eye(5), seed=seed, popsize=20)
        worst_mean, worst_cond, info = run_until_stopped(strategy, max_updates=400)
        assert strategy.stopped and info["stopped"] and info["stop"], seed
        assert worst_mean < 10.0 and worst_cond < 1e10, (seed, worst_mean, worst_cond)
        json.dumps(info["stop"])  # pycma's reasons, as JSON
        frozen = strategy.mean.copy(), strategy.cov.copy()
        thetas = strategy.ask()
        after = strategy.tell(thetas, rastrigin_reward(thetas))
        np.testing.assert_array_equal(strategy.mean, frozen[0])
        np.testing.assert_array_equal(strategy.cov, frozen[1])
        assert after["stopped"] and after["kl"] == 0.0
        assert after["best_reward"] >= max(info["reward_max"], after["reward_max"])


def test_ipop_restart_doubles_the_population_and_restarts_from_the_initial_mean() -> None:
    strategy = make_strategy("cmaes", np.full(3, 2.0), np.eye(3), seed=3, restarts=2)
    sizes, restarts = [strategy.batch_size], []
    for _ in range(2000):
        thetas = strategy.ask()
        info = strategy.tell(thetas, rastrigin_reward(thetas))
        if info["restart"] > len(restarts):
            restarts.append(info["stop"])
            sizes.append(strategy.batch_size)
            np.testing.assert_array_equal(strategy.mean, np.full(3, 2.0))  # back to x0, as cma.fmin
            np.testing.assert_allclose(strategy.cov, np.eye(3), rtol=1e-3)  # pycma: C0 ≈ I
        if strategy.stopped:
            break
    assert sizes == [7, 14, 28] and len(restarts) == 2 and all(restarts)
    assert strategy.stopped and info["restart"] == 2 and info["popsize"] == 28


def test_state_round_trip_through_json_and_npz_is_exact_across_a_restart(tmp_path: object) -> None:
    original = make_strategy("cmaes", np.full(3, 2.0), np.eye(3), seed=4, restarts=1)
    while original.restarts_done == 0:
        thetas = original.ask()
        original.tell(thetas, rastrigin_reward(thetas))
    for _ in range(3):
        thetas = original.ask()
        original.tell(thetas, rastrigin_reward(thetas))
    data, arrays = original.get_state()
    assert all(a.dtype != object for a in arrays.values())
    clone = make_strategy("cmaes", np.full(3, 2.0), np.eye(3), seed=99, restarts=1)
    clone.set_state(json.loads(json.dumps(data)), {k: np.array(v) for k, v in arrays.items()})
    assert clone.batch_size == original.batch_size == 14
    for strategy in (original, clone):
        for _ in range(5):
            thetas = strategy.ask()
            strategy.tell(thetas, rastrigin_reward(thetas))
    np.testing.assert_array_equal(clone.mean, original.mean)
    np.testing.assert_array_equal(clone.cov, original.cov)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"tolfunn": 1e-9}, ValueError, r"unknown pycma option\(s\) \['tolfunn'\]"),
        ({"popsize": 10}, ValueError, "'popsize' is set by the strategy"),
        ({"randn": None}, ValueError, "'randn' is set by the strategy"),
        ({"tolfun": object()}, ValueError, r"cma_options\.tolfun: must be a number"),
        ({"tolfun": "9**9**8"}, ValueError, r"cma_options\.tolfun: .*pycma evaluates strings"),
        ([("tolfun", 1e-9)], TypeError, "cma_options must be a mapping"),
    ],
)
def test_cma_options_are_checked(options: object, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        make_strategy("cmaes", np.zeros(2), np.eye(2), cma_options=options)


def test_valid_options_reach_pycma_and_other_parameters_are_checked() -> None:
    strategy = make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0, cma_options={"tolfun": 1e-3})
    assert float(strategy._es.opts["tolfun"]) == 1e-3
    for bad in ({"restarts": -1}, {"incpopsize": 0.5}, {"popsize": 1}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            make_strategy("cmaes", np.zeros(2), np.eye(2), **bad)


def _trained_state() -> tuple[dict, dict]:
    strategy = make_strategy("cmaes", np.zeros(3), np.eye(3), seed=0)
    for _ in range(3):
        thetas = strategy.ask()
        strategy.tell(thetas, rastrigin_reward(thetas))
    return strategy.get_state()


def _nan_c(data: dict, arrays: dict) -> None:
    arrays["cma.sm.C"] = np.full((3, 3), np.nan)


def _wrong_path_shape(data: dict, arrays: dict) -> None:
    arrays["cma.adapt_sigma.ps"] = np.zeros(4)  # the evolution path of σ


def _replace_a_method(data: dict, arrays: dict) -> None:
    data["cma"]["kinds"]["sm.eigenmethod"] = "scalar"
    data["cma"]["values"]["sm.eigenmethod"] = "os.system"


def _outside_pycma(data: dict, arrays: dict) -> None:
    data["cma"]["kinds"]["opts.randn"] = "scalar"
    data["cma"]["values"]["opts.randn"] = None


def _pickle_blob(data: dict, arrays: dict) -> None:
    arrays["cma_pickle"] = np.zeros(10, dtype=np.uint8)


def _huge_dimension(data: dict, arrays: dict) -> None:
    data["cma"]["values"]["N"] = 10**9


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_nan_c, r"cma\.sm\.C"),
        (_wrong_path_shape, r"cma\.adapt_sigma\.ps has shape \(4,\)"),
        (_replace_a_method, r"cma\.sm\.eigenmethod would replace pycma's"),
        (_outside_pycma, r"cma\.opts\.randn is not part of pycma's search state"),
        (_pickle_blob, r"unexpected array\(s\) \['cma_pickle'\]"),
        (_huge_dimension, r"cma\.N is 1000000000"),
    ],
)
def test_hand_edited_pycma_state_is_refused_naming_the_field(edit: object, message: str) -> None:
    data, arrays = _trained_state()
    edit(data, arrays)  # type: ignore[operator]
    fresh = make_strategy("cmaes", np.zeros(3), np.eye(3), seed=0)
    with pytest.raises(ValueError, match=message):
        fresh.set_state(data, arrays)
