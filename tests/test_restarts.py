"""IPOP restarts of the REPS family and DREPS' memory of converged optima (DREPS-IPOP).

A 2-D sphere with N = 10 converges (largest std < 1e-3 × initial) within ~40 updates, so every test
below sees restarts within a few hundred cheap updates.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from test_trainer import QuadEnv

from trainers import DREPS
from trainers.save_util import json_default
from trainers.strategies import make_strategy
from trainers.strategies.base import Strategy
from trainers.strategies.restarts import RESTART_TOLSTD

START, N0 = np.full(2, 3.0), 10


def sphere(thetas: np.ndarray) -> np.ndarray:
    return -np.sum(thetas**2, axis=1)


def run(strategy: Strategy, updates: int, n: int = N0) -> list[dict[str, Any]]:
    """``updates`` ask/tell rounds on the sphere, asking ``batch_size`` when the strategy has one."""
    infos = []
    for _ in range(updates):
        thetas = strategy.ask(getattr(strategy, "batch_size", None) or n)
        infos.append(strategy.tell(thetas, sphere(thetas)))
    return infos


def make(name: str = "dreps", seed: int = 0, **params: Any) -> Strategy:
    return make_strategy(name, START, np.eye(2), seed=seed, n_reuse=4 * N0, **params)


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_default_is_no_restart_and_identical_numbers(name: str) -> None:
    default, explicit = make(name), make(name, restarts=0, incpopsize=3)
    a, b = run(default, 80), run(explicit, 80)
    np.testing.assert_array_equal(default.mean, explicit.mean)
    np.testing.assert_array_equal(default.cov, explicit.cov)
    for x, y in zip(a, b, strict=True):
        assert x["kl"] == y["kl"] and x["eta"] == y["eta"]
        assert "restart" not in x and "clusters_memory" not in x
    assert default.batch_size is None and not default.stopped  # type: ignore[attr-defined]
    # collapsed well past the restart test: no restart without restarts
    assert np.sqrt(np.linalg.eigvalsh(default.cov)[-1]) < RESTART_TOLSTD


@pytest.mark.parametrize("name", ["reps", "dreps"])
def test_restarting_run_equals_the_plain_one_until_its_first_restart(name: str) -> None:
    plain, restarting = make(name), make(name, restarts=3)
    plain_infos, restart_infos = run(plain, 60), run(restarting, 60)
    first = next(i for i, info in enumerate(restart_infos) if info["restarted"])
    for x, y in zip(plain_infos[: first + 1], restart_infos[: first + 1], strict=True):
        assert x["kl"] == y["kl"] and x["reward_max"] == y["reward_max"]
    assert list(restart_infos[first]["stop"]) in (["tolstd"], ["tolfun"])  # a stop dict, as pycma's


def test_restart_doubles_the_population_and_the_reuse_and_starts_from_the_initial_policy() -> None:
    strategy = make("reps", restarts=2)
    initial = strategy.policy
    assert strategy.batch_size is None  # type: ignore[attr-defined]
    infos = run(strategy, 200)
    restarts = [i for i, info in enumerate(infos) if info["restarted"]]
    assert len(restarts) == 2
    assert [infos[i]["popsize"] for i in (0, restarts[0] + 1, restarts[1] + 1)] == [10, 20, 40]
    assert strategy.restarts_done == 2 and strategy._n_reuse(40) == 160  # type: ignore[attr-defined]
    assert infos[-1]["stopped"] and strategy.stopped  # type: ignore[attr-defined]
    assert len(strategy.optima) == 3  # type: ignore[attr-defined]
    # the update right after a restart starts from the initial distribution with an empty buffer
    assert infos[restarts[0] + 1]["n_samples"] == 20
    fresh = make("reps", restarts=2)
    run(fresh, restarts[0] + 1)
    assert fresh.policy.kl(initial) == 0.0
    # stopped: the distribution no longer changes, and the harness reads ``stopped``
    frozen = strategy.policy
    run(strategy, 3)
    assert strategy.policy is frozen


def test_dreps_memory_repulsors_are_in_every_later_update() -> None:
    strategy = make("dreps", restarts=3, restart_memory=True)
    infos = run(strategy, 150)
    restarts = [i for i, info in enumerate(infos) if info["restarted"]]
    assert len(restarts) >= 2
    updating = [info for info in infos if "clusters_memory" in info]  # a stopped strategy only reports
    assert len(updating) == len(infos) or all(info["stopped"] for info in infos[len(updating) :])
    for i, info in enumerate(updating):
        kept = sum(r < i for r in restarts)
        assert len(info["clusters_memory"]) == kept
        assert info["n_low"] == len(info["clusters_low"]) + kept or info["guard"] in (
            "attractors-only",
            "reps",
            "interpolate",
        )
    # the repulsors sit at the converged means with memory_scale² × the initial covariance
    memory = strategy.memory_repulsors()  # type: ignore[attr-defined]
    for repulsor, (optimum, _) in zip(memory, strategy.optima, strict=True):  # type: ignore[attr-defined]
        np.testing.assert_array_equal(repulsor.mean, optimum.mean)
        np.testing.assert_array_equal(repulsor.cov, 0.25 * np.eye(2))
    # a count keeps the most recent ones only; False (the default) none
    last = make("dreps", restarts=3, restart_memory=1, memory_scale=1.0)
    assert max(len(info.get("clusters_memory", ())) for info in run(last, 150)) == 1
    assert all(np.array_equal(g.cov, np.eye(2)) for g in last.memory_repulsors())  # type: ignore[attr-defined]
    none = make("dreps", restarts=3)
    assert all(not info.get("clusters_memory") for info in run(none, 150))


def test_memory_repulsors_get_their_own_share_of_nu_min() -> None:
    """The memory repulsors' ν (the last entries of ``info["nu"]``) respect their floor, in units of the
    batch's reward range: ``nu_min`` shared among them by default, ``memory_nu_min`` when given."""
    for total, params in ((0.002, {}), (0.0, {"memory_nu_min": 0.0}), (0.05, {"memory_nu_min": 0.05})):
        strategy = make("dreps", restarts=3, restart_memory=True, **params)
        while strategy.restarts_done < 2:  # type: ignore[attr-defined]
            run(strategy, 1)
        kept = len(strategy.memory_repulsors())  # type: ignore[attr-defined]
        rng = np.random.default_rng(0)
        for _ in range(5):
            thetas = strategy.policy.sample(40, rng)
            rewards = sphere(thetas)
            log_q = strategy.policy.logpdf(thetas)
            _, info = strategy._update(thetas, rewards, log_q, log_q)  # type: ignore[attr-defined]
            assert len(info["clusters_memory"]) == kept == 2
            if info["guard"] in ("none", "backtrack"):
                memory_nu = info["nu"][-kept:] / np.ptp(rewards)
                floor = total / kept * info["backtrack_scale"]
                assert np.all(memory_nu >= floor * (1 - 1e-6) - 1e-12)


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_kl_bound_holds_after_every_update_with_restarts(name: str) -> None:
    strategy = make(name, restarts=4)
    bound = strategy.params["epsilon"] * (1 + strategy.params["kl_tolerance"]) + 1e-12
    restarted = 0
    for _ in range(200):
        old = strategy.policy
        thetas = strategy.ask(strategy.batch_size or N0)  # type: ignore[attr-defined]
        info = strategy.tell(thetas, sphere(thetas))
        assert info["kl"] <= bound
        if info["restarted"]:  # the restart itself is a jump back to the initial policy, not an update
            restarted += 1
        elif not info["stopped"]:
            assert strategy.policy.kl(old) == pytest.approx(info["kl"], rel=1e-9, abs=1e-12)
    assert restarted >= 2


@pytest.mark.parametrize("name", ["reps", "dreps"])
def test_same_seed_same_restarting_run(name: str) -> None:
    a, b = make(name, seed=7, restarts=3), make(name, seed=7, restarts=3)
    infos_a, infos_b = run(a, 150), run(b, 150)
    assert [i["restart"] for i in infos_a] == [i["restart"] for i in infos_b]
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)


def _through_a_file(data: dict[str, Any], arrays: dict[str, np.ndarray]) -> tuple[dict, dict]:
    """What a model file does to a state: JSON for the data, ``npz`` (no pickles) for the arrays."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as npz:
        loaded = {key: npz[key] for key in npz.files}
    return json.loads(json.dumps(data, default=json_default)), loaded


@pytest.mark.parametrize("name", ["reps", "dreps"])
def test_state_round_trip_after_a_restart_resumes_exactly(name: str) -> None:
    original = make(name, seed=2, restarts=4)
    infos = run(original, 90)
    assert infos[-1]["restart"] >= 1
    clone = make(name, seed=99, restarts=4)
    clone.set_state(*_through_a_file(*original.get_state()))
    assert clone.restarts_done == original.restarts_done  # type: ignore[attr-defined]
    assert clone.batch_size == original.batch_size  # type: ignore[attr-defined]
    assert len(clone.optima) == len(original.optima)  # type: ignore[attr-defined]
    a, b = run(original, 60), run(clone, 60)
    assert [i["restart"] for i in a] == [i["restart"] for i in b]
    np.testing.assert_array_equal(original.mean, clone.mean)
    np.testing.assert_array_equal(original.cov, clone.cov)


def test_trainer_save_load_resumes_a_restarting_dreps(tmp_path: Path) -> None:
    kwargs = {"seed": 3, "n_reuse": 40, "restarts": 3}
    model = DREPS(QuadEnv(), n_rollouts=10, **kwargs).learn(600)
    assert model.strategy.restarts_done >= 1  # type: ignore[attr-defined]
    model.save(tmp_path / "model")
    restored = DREPS.load(tmp_path / "model.zip", env=QuadEnv())
    assert restored.strategy.params == model.strategy.params
    assert restored.strategy.batch_size == model.strategy.batch_size  # type: ignore[attr-defined]
    model.learn(400), restored.learn(400)
    np.testing.assert_array_equal(restored.strategy.mean, model.strategy.mean)
    np.testing.assert_array_equal(restored.strategy.cov, model.strategy.cov)
    assert restored.strategy.restarts_done == model.strategy.restarts_done  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("name", "kwargs", "message"),
    [
        ("reps", {"restarts": -1}, "restarts"),
        ("reps", {"restarts": 1.5}, "restarts"),
        ("dreps", {"incpopsize": 0.5}, "incpopsize"),
        ("dreps", {"incpopsize": True}, "incpopsize"),
        ("dreps", {"restart_memory": -2}, "restart_memory"),
        ("dreps", {"restart_memory": "all"}, "restart_memory"),
        ("dreps", {"memory_scale": 0.0}, "memory_scale"),
        ("ndreps", {"memory_nu_min": -1.0}, "memory_nu_min"),
        ("reps", {"restart_memory": True}, "restart_memory"),
    ],
)
def test_bad_restart_parameters_are_refused(name: str, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make(name, **kwargs)


def test_the_harness_runs_a_restarting_dreps_past_its_first_convergence() -> None:
    from trainers.experiments.bench.running import build_problem, run_one

    problem = build_problem({"kind": "function", "function": "sphere", "dim": 2, "init_mean": 3.0})
    spec = {"strategy": "dreps", "n": 10, "params": {"n_reuse": 40, "restarts": 2}}
    record, _ = run_one(problem, spec, "dreps-r2", 0, 4000)
    assert record.stop in ("stopped", "budget", "solved") and not record.collapsed
    assert record.hits_mean[-1] is not None


def test_gym_env_make_is_unaffected() -> None:  # the registry still builds a plain trainer
    model = DREPS(gym.make("dreps_gym/Multimodal2D-v0"), n_rollouts=20, seed=0)
    assert model.strategy.batch_size is None  # type: ignore[attr-defined]


def test_ipop_growth_stops_at_the_documented_bound_without_overflow() -> None:
    """``restart_count = 1000`` overflowed ``incpopsize ** k`` ("Maximum allowed dimension exceeded");
    the growth is computed in logarithms and stops at the bound; no reuse grows to no reuse."""
    from dreps_gym.limits import MAX_POPULATION, grown

    assert grown(20, 2.0, 3, MAX_POPULATION) == 160
    assert grown(20, 2.0, 5000, MAX_POPULATION) == MAX_POPULATION
    assert grown(0, 2.0, 7, MAX_POPULATION) == 0
    assert grown(400, 1.0, 10**6, MAX_POPULATION) == 400
