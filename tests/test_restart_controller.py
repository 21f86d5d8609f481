"""The restart controller around any strategy, and the one stop contract every strategy keeps.

Every registered strategy's ``tell`` returns the keys of ``INFO_KEYS`` with their types and reports its
stop reasons as a dict (``{}`` while it runs), as pycma's ``OOOptimizer.stop()``; the controller
restarts whichever strategy it wraps when that strategy's own stop test fires.
"""

from __future__ import annotations

import importlib.util
import json
import zipfile
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from test_trainer import QuadEnv

from trainers import EpisodicTrainer
from trainers.strategies import CMAES, DREPS, REPS, STRATEGIES, Restarts, make_strategy
from trainers.strategies.base import INFO_KEYS, Strategy
from trainers.strategies.restarts import RESTART_DEFAULTS, TOLUPSIGMA, Run

PACKAGES = {"cmaes": "cma", "lra-cma": "cmaes", "sep-cma": "cmaes"}


def sphere(thetas: np.ndarray) -> np.ndarray:
    return -np.sum(thetas**2, axis=1)


def _needs(name: str) -> None:
    package = PACKAGES.get(name)
    if package is not None and importlib.util.find_spec(package) is None:
        pytest.skip(f"{name} needs the {package} package")


def _restartable(name: str) -> bool:
    return "restarts" in getattr(STRATEGIES[name], "defaults", {})


def _of_type(value: Any, kind: Any) -> bool:
    """``isinstance``, with a bool counting as a bool only (not as the int it also is)."""
    if kind is bool:
        return isinstance(value, bool)
    return isinstance(value, kind) and not isinstance(value, bool)


#: The strategies the package ships (other test modules register their own, e.g. a faulty one, into the
#: same registry before this list is made).
SHIPPED = sorted(name for name, kind in STRATEGIES.items() if kind.__module__.startswith("trainers."))
CASES = [(name, 0) for name in SHIPPED] + [(name, 2) for name in SHIPPED if _restartable(name)]


@pytest.mark.parametrize(("name", "restarts"), CASES)
def test_every_strategy_returns_the_common_info_keys_and_a_stop_dict(name: str, restarts: int) -> None:
    _needs(name)
    params = {"restarts": restarts} if restarts else {}
    strategy = make_strategy(name, np.full(2, 3.0), np.eye(2), seed=0, **params)
    assert strategy.stop() == {} and not strategy.stopped
    stopped_on = []
    for _ in range(250):
        thetas = strategy.ask(strategy.batch_size or 10)
        info = strategy.tell(thetas, sphere(thetas))
        for key, kind in INFO_KEYS.items():
            assert _of_type(info[key], kind), (key, info[key])
        assert info["popsize"] == len(thetas)
        json.dumps(info["stop"])  # reason -> a JSON value, as in a model file
        if info["stop"]:
            stopped_on.append(set(info["stop"]))
        assert info["stopped"] == strategy.stopped
        if not strategy.stopped:
            assert strategy.stop() == {}
    if strategy.stopped:  # the reasons once it halted are the ones the halting tell reported
        assert set(strategy.stop()) == stopped_on[-1]
    if restarts:
        assert {"restart", "restarted", "n_optima"} <= set(info)
        assert len(stopped_on) == strategy.restarts_done + int(strategy.stopped)
        assert len(strategy.optima) == len(stopped_on)  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", [name for name in sorted(STRATEGIES) if _restartable(name)])
def test_no_restarts_is_the_strategy_itself_and_restarts_wrap_it(name: str) -> None:
    _needs(name)
    plain = make_strategy(name, np.zeros(2), np.eye(2), seed=0, restarts=0)
    assert type(plain) is STRATEGIES[name] and plain.restarts_left == 0
    wrapped = make_strategy(name, np.zeros(2), np.eye(2), seed=0, restarts=3)
    assert isinstance(wrapped, Restarts) and type(wrapped.strategy) is STRATEGIES[name]
    assert wrapped.restarts_left == 3 and wrapped.params["restarts"] == 3 and wrapped.name == plain.name


def test_a_restarting_strategy_is_built_by_the_controller_only() -> None:
    with pytest.raises(ValueError, match=r"restarts=2: the restarts are run by a controller.*make_strategy"):
        REPS(np.zeros(2), np.eye(2), restarts=2)
    with pytest.raises(ValueError, match=r"restarts=0: the restarts are run by a controller"):
        CMAES(np.zeros(2), np.eye(2), run=Run())


class HaltAfterThree(Strategy):
    """A strategy of one's own: the mean moves to the best sample, and it halts after three updates."""

    name = "halt-after-three"
    defaults: ClassVar[dict[str, Any]] = {**RESTART_DEFAULTS}

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: Any = None, **params: Any) -> None:
        self.run = params.pop("run", None)
        super().__init__(mean, cov, seed)
        self.params = {**self.defaults, **params}

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        old = self.policy
        if not self._stopped:
            self._policy = self.policy.moved(thetas[int(np.argmax(rewards))])
            self.n_updates += 1
        stop = {"updates": 3} if self.n_updates % 3 == 0 and not self._stopped else {}
        if stop:
            self._stopped, self._stop = True, stop
        return {"kl": self.policy.kl(old), "reward_mean": float(rewards.mean()), "stop": stop}


def test_the_controller_restarts_a_strategy_of_ones_own_with_a_growing_population() -> None:
    built: list[Run] = []

    def factory(run: Run, rng: np.random.Generator) -> Strategy:
        built.append(run)
        return HaltAfterThree(np.zeros(2), np.eye(2), seed=rng, run=run)

    strategy = Restarts(factory, restarts=2, incpopsize=3.0, seed=0)
    sizes, restarted = [], []
    for _ in range(12):
        n = strategy.batch_size or 4
        sizes.append(n)
        info = strategy.tell(strategy.ask(n), -np.ones(n))
        restarted.append(info["restarted"])
    assert sizes == [4] * 3 + [12] * 3 + [36] * 6  # N₀ = the first ask's n, then N₀ · 3^k
    assert restarted == [False, False, True, False, False, True] + [False] * 6
    assert strategy.stopped and strategy.restarts_done == 2 and len(strategy.optima) == 3
    assert strategy.stop() == {"updates": 3} and strategy.n_updates == 9  # the count goes on
    assert len({id(run) for run in built}) == 1 and all(r is strategy.strategy.run for r in built)


def test_a_final_stop_reason_ends_a_restarting_cma_es_with_restarts_left() -> None:
    pytest.importorskip("cma")
    strategy = make_strategy(
        "cmaes", np.zeros(2), np.eye(2), seed=0, restarts=2, cma_options={"ftarget": 1e9}
    )
    thetas = strategy.ask()
    info = strategy.tell(thetas, sphere(thetas))
    assert "ftarget" in info["stop"] and info["stopped"] and strategy.stopped
    assert strategy.restarts_done == 0 and strategy.restarts_left == 0 and len(strategy.optima) == 1


def test_a_restarting_cma_es_keeps_its_optima_through_a_model_file(tmp_path: Path) -> None:
    pytest.importorskip("cma")
    model = EpisodicTrainer(QuadEnv(dim=3), strategy="cmaes", seed=4, restarts=2)
    while model.strategy.restarts_done < 1:  # type: ignore[attr-defined]
        model.learn(model.rollouts_per_update, reset_num_timesteps=False)
    model.save(tmp_path / "model")
    restored = EpisodicTrainer.load(tmp_path / "model.zip", env=QuadEnv(dim=3))
    (before,), (after,) = model.strategy.optima, restored.strategy.optima  # type: ignore[attr-defined]
    np.testing.assert_array_equal(before[0].mean, after[0].mean)
    assert before[1] == after[1]


def test_a_strategy_class_with_restarts_is_wrapped_and_saved_as_its_class(tmp_path: Path) -> None:
    model = EpisodicTrainer(QuadEnv(), strategy=DREPS, n_rollouts=10, seed=0, restarts=1, n_reuse=40)
    assert isinstance(model.strategy, Restarts)
    model.learn(400).save(tmp_path / "model")
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        saved = json.loads(archive.read("data.json"))["strategy"]
    assert saved["class"] == "trainers.strategies.dreps:DREPS" and saved["params"]["restarts"] == 1
    restored = EpisodicTrainer.load(tmp_path / "model.zip", env=QuadEnv(), strategy=DREPS)
    assert restored.strategy.restarts_done == model.strategy.restarts_done  # type: ignore[attr-defined]
    np.testing.assert_array_equal(restored.strategy.mean, model.strategy.mean)


def test_a_stop_saved_as_a_reason_name_loads_as_a_stop_dict() -> None:
    """Files from before the stop dicts hold the REPS family's stop as a string ("" for none)."""
    strategy = make_strategy("dreps", np.zeros(2), np.eye(2), seed=0)
    while not strategy.stopped:
        thetas = strategy.ask(20)
        strategy.tell(thetas, thetas.sum(axis=1))
    data, arrays = strategy.get_state()
    assert data["stop"] == {"tolupsigma": TOLUPSIGMA}
    data["stop"] = "tolupsigma"
    clone = make_strategy("dreps", np.zeros(2), np.eye(2), seed=1)
    clone.set_state(data, arrays)
    assert clone.stopped and clone.stop() == {"tolupsigma": TOLUPSIGMA}
    data["stop"] = ["tolupsigma"]
    with pytest.raises(ValueError, match=r"strategy\.stop: must map stop reasons"):
        clone.set_state(data, arrays)


def test_a_config_with_restarts_is_checked_by_building_the_restarting_strategy() -> None:
    """The config check built ``cls(..., restarts=9)`` itself, which a strategy no controller runs refuses."""
    import yaml

    from trainers.experiments.config import ConfigError, validate_config

    raw = yaml.safe_load((Path(__file__).parents[1] / "configs" / "multimodal2d.yaml").read_text())
    raw["strategies"] = {"dreps": {"restarts": 9, "incpopsize": 2}, "reps": {"restarts": 1}}
    config = validate_config(raw)
    assert config["strategies"]["dreps"]["restarts"] == 9
    raw["strategies"] = {"dreps": {"restarts": 9, "incpopsize": 0.5}}
    with pytest.raises(
        ConfigError, match=r"strategies\.dreps\.incpopsize: invalid value: incpopsize must be"
    ):
        validate_config(raw)
