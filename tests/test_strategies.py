"""Ask/tell strategies: determinism, REPS equivalence, the KL guard over a run, reuse, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from envs.multimodal import MultimodalEnv
from trainers.strategies import STRATEGIES, make_strategy
from trainers.strategies.base import Strategy


def run(strategy: Strategy, updates: int = 6, n: int = 100) -> list[dict]:
    env = MultimodalEnv()
    infos = []
    for _ in range(updates):
        thetas = strategy.ask(n)
        rewards, _ = env.evaluate_batch(thetas)
        infos.append(strategy.tell(thetas, rewards))
    return infos


@pytest.mark.parametrize("name", ["reps", "ndreps", "nreps", "dreps"])
def test_same_seed_same_run(name: str) -> None:
    a = make_strategy(name, np.zeros(2), np.eye(2), seed=3)
    b = make_strategy(name, np.zeros(2), np.eye(2), seed=3)
    run(a), run(b)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)


def test_dreps_without_clusters_equals_reps_over_a_run() -> None:
    reps = make_strategy("reps", np.zeros(2), np.eye(2), seed=5, variant="paper")
    dreps = make_strategy("dreps", np.zeros(2), np.eye(2), seed=5, n_low=0, n_high=0, variant="paper")
    reps_infos, dreps_infos = run(reps, 10), run(dreps, 10)
    np.testing.assert_allclose(dreps.mean, reps.mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dreps.cov, reps.cov, rtol=1e-9, atol=1e-12)
    for a, b in zip(reps_infos, dreps_infos, strict=True):
        assert b["eta"] == pytest.approx(a["eta"], rel=1e-9)
        np.testing.assert_allclose(b["weights"], a["weights"], rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_kl_bound_holds_after_every_update_and_info_is_complete(name: str) -> None:
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=0)
    env = MultimodalEnv()
    for _ in range(10):
        old_policy = strategy.policy
        thetas = strategy.ask(100)
        info = strategy.tell(thetas, env.evaluate_batch(thetas)[0])
        for key in ("kl", "eta", "nu", "omega", "n_low", "n_high", "guard", "ess", "entropy"):
            assert key in info
        assert strategy.policy.kl(old_policy) == pytest.approx(info["kl"], rel=1e-9, abs=1e-12)
        assert info["kl"] <= 0.5 * (1 + strategy.params["kl_tolerance"]) + 1e-12
    assert strategy.n_updates == 10


def test_paper_defaults() -> None:
    dreps = make_strategy("dreps", np.zeros(2), np.eye(2))
    assert dreps.params["epsilon"] == 0.5 and dreps.params["xi"] == 5.0 and dreps.params["chi"] == 1.0
    assert dreps.params["n_low"] == 4 and dreps.params["n_high"] == 1
    # reuse: 4 earlier rollouts per rollout of the batch (the improved default), the paper's 400 for REPS
    assert dreps.params["n_reuse"] is None and dreps._n_reuse(50) == 200  # type: ignore[attr-defined]
    reps = make_strategy("reps", np.zeros(2), np.eye(2))
    assert reps._n_reuse(50) == 400 and reps._n_reuse(20) == 400  # type: ignore[attr-defined]
    ndreps = make_strategy("ndreps", np.zeros(2), np.eye(2))
    assert ndreps.params["n_low"] == 3 and ndreps.params["n_high"] == 0
    assert STRATEGIES["nreps"] is STRATEGIES["ndreps"]


def test_reuse_buffer_is_fifo_and_bounded() -> None:
    strategy = make_strategy("reps", np.zeros(2), np.eye(2), seed=0, n_reuse=150)
    infos = run(strategy, 4)
    assert [info["n_samples"] for info in infos] == [100, 200, 250, 250]


def test_mixture_weighting_differs_from_plain_reuse() -> None:
    mixture = make_strategy("reps", np.zeros(2), np.eye(2), seed=0)
    plain = make_strategy("reps", np.zeros(2), np.eye(2), seed=0, reuse_weighting="none")
    run(mixture, 3), run(plain, 3)
    assert not np.allclose(mixture.mean, plain.mean)


def test_state_round_trip_resumes_exactly() -> None:
    original = make_strategy("dreps", np.zeros(2), np.eye(2), seed=1)
    run(original, 3)
    data, arrays = original.get_state()
    clone = make_strategy("dreps", np.zeros(2), np.eye(2), seed=99)
    clone.set_state(data, arrays)
    run(original, 3), run(clone, 3)
    np.testing.assert_array_equal(original.mean, clone.mean)
    np.testing.assert_array_equal(original.cov, clone.cov)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": -0.5}, "epsilon"),
        ({"n_reuse": -1}, "n_reuse"),
        ({"reuse_weighting": "balance"}, "reuse_weighting"),
        ({"n_clusters": 0}, "n_clusters"),
        ({"xi": float("nan")}, "xi"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_bad_parameters_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_strategy("dreps", np.zeros(2), np.eye(2), **kwargs)


def test_bad_names_covariances_and_batches_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown strategy name"):
        make_strategy("ppo-reps", np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="positive definite"):
        make_strategy("reps", np.zeros(2), -np.eye(2))
    strategy = make_strategy("reps", np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="rewards contain NaN"):
        strategy.tell(np.zeros((3, 2)), np.array([1.0, np.nan, 2.0]))
    with pytest.raises(ValueError, match="thetas must have 2 columns"):
        strategy.tell(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match=r"n must be an integer in \[1, "):
        strategy.ask(0)
    assert strategy.n_updates == 0 and np.array_equal(strategy.mean, np.zeros(2))


def test_random_search_mean_starts_at_the_initial_mean_and_only_improves() -> None:
    """The reported mean is the best evaluated point, the initial mean included."""
    start = np.array([0.3, -0.2])
    strategy = make_strategy("random", start, np.eye(2), seed=0)

    def peaked(thetas: np.ndarray) -> np.ndarray:  # the initial mean is the optimum
        return -np.sum((np.atleast_2d(thetas) - start) ** 2, axis=1)

    first = strategy.ask(10)
    np.testing.assert_array_equal(first[0], start)
    assert np.all(first[1:] != start)
    strategy.tell(first, peaked(first))
    for _ in range(5):
        thetas = strategy.ask(10)
        assert not np.any(np.all(thetas == start, axis=1))  # the mean is evaluated once, not every batch
        strategy.tell(thetas, peaked(thetas))
    np.testing.assert_array_equal(strategy.mean, start)

    shifted = make_strategy("random", start, np.eye(2), seed=0)
    history = []
    for _ in range(6):
        thetas = shifted.ask(10)
        shifted.tell(thetas, peaked(thetas - 1.0))
        history.append(float(peaked(shifted.mean - 1.0)[0]))
    assert history == sorted(history) and history[0] >= float(peaked(start - 1.0)[0])
    assert not np.array_equal(shifted.mean, start)
