"""The improved DREPS' step-size adaptation (CSA inside the KL bound)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from test_save_load import _edited
from test_trainer import MULTIMODAL

from dreps_gym import Gaussian
from dreps_gym.adaptation import advance_path, expected_norm, scale_within_bound, step_size_constants
from envs.multimodal import default_optima, multimodal_reward
from trainers import DREPS
from trainers.strategies import make_strategy


def sphere(thetas: np.ndarray) -> np.ndarray:
    return -np.sum((thetas - 3.0) ** 2, axis=1)


def test_constants_are_cma_es_values() -> None:
    rate, damping = step_size_constants(10.0, 10)
    assert rate == pytest.approx(12.0 / 25.0)
    assert damping == pytest.approx(1.0 + 12.0 / 25.0)  # √(9/11) < 1: no extra damping
    _, damped = step_size_constants(50.0, 2)
    assert damped == pytest.approx(1.0 + 52.0 / 57.0 + 2.0 * (np.sqrt(49.0 / 3.0) - 1.0))
    assert expected_norm(1000) == pytest.approx(np.sqrt(1000) * (1 - 1 / 4000), rel=1e-6)


def test_random_selection_leaves_the_scale_alone_on_average() -> None:
    """Weighted-mean moves of pure noise, N(0, Σ/n_eff), give a path of expected length: log factor ≈ 0."""
    rng = np.random.default_rng(0)
    dim, n_eff = 8, 12.0
    policy = Gaussian(np.zeros(dim), np.diag(np.linspace(0.5, 4.0, dim)))
    path, logs = np.zeros(dim), []
    for _ in range(4000):
        step = policy.chol @ rng.standard_normal(dim) / np.sqrt(n_eff)
        path, log_factor = advance_path(path, step, policy, n_eff)
        logs.append(log_factor)
    assert abs(np.mean(logs[100:])) < 0.01


def test_consistent_moves_widen_and_no_moves_narrow() -> None:
    policy = Gaussian(np.zeros(4), np.eye(4))
    path = np.zeros(4)
    for _ in range(10):
        path, widen = advance_path(path, np.full(4, 0.5), policy, 10.0)
    assert widen > 0.0
    path = np.zeros(4)
    for _ in range(10):
        path, narrow = advance_path(path, np.zeros(4), policy, 10.0)
    assert narrow < 0.0


@pytest.mark.parametrize("log_factor", [-30.0, -1.0, 0.0, 0.3, 5.0, 40.0])
def test_scaling_never_breaks_the_bound(log_factor: float) -> None:
    old = Gaussian(np.zeros(3), np.eye(3))
    new = Gaussian(np.array([0.5, 0.0, 0.0]), np.diag([0.6, 1.0, 1.2]))
    bound = 0.5
    scaled, factor, kl = scale_within_bound(old, new, log_factor, bound)
    assert kl <= bound and kl == pytest.approx(scaled.kl(old), abs=1e-12)
    np.testing.assert_allclose(scaled.cov, factor * new.cov, rtol=1e-12)
    np.testing.assert_array_equal(scaled.mean, new.mean)
    if log_factor == 0.0:
        assert factor == 1.0 and scaled is new
    if abs(log_factor) < 0.5:  # small changes fit the bound whole
        assert factor == pytest.approx(np.exp(log_factor))


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_kl_bound_holds_with_step_size_adaptation(name: str) -> None:
    strategy = make_strategy(name, np.zeros(5), np.eye(5), seed=2, variant="improved", n_reuse=80)
    optima = default_optima(5)
    bound = strategy.params["epsilon"] * (1 + strategy.params["kl_tolerance"])
    factors = []
    for _ in range(150):
        old = strategy.policy
        thetas = strategy.ask(20)
        info = strategy.tell(thetas, multimodal_reward(thetas, optima))
        assert strategy.policy.kl(old) <= bound and info["kl"] == pytest.approx(strategy.policy.kl(old))
        factors.append(info["step_size_factor"])
    assert min(factors) < 1.0 < max(factors)  # it both widens and narrows


def test_dreps_path_follows_plain_reps_weights_not_the_clusters() -> None:
    """The path reads the rewards (REPS' weights on the same samples), not the clusters' steering."""
    from dreps_gym import reps_weights
    from dreps_gym.adaptation import advance_path

    strategy = make_strategy("dreps", np.zeros(3), np.eye(3), seed=5, n_reuse=0)
    old = strategy.policy
    thetas = strategy.ask(30)
    rewards = multimodal_reward(thetas, default_optima(3))
    info = strategy.tell(thetas, rewards)
    assert info["n_low"] + info["n_high"] > 0  # the clusters did steer this update
    plain, _ = reps_weights(rewards, strategy.params["epsilon"])
    expected, _ = advance_path(np.zeros(3), plain @ thetas - old.mean, old, 1.0 / float(plain @ plain))
    np.testing.assert_allclose(strategy._path, expected, rtol=1e-9, atol=1e-12)
    steered, _ = advance_path(np.zeros(3), info["weights"] @ thetas - old.mean, old, info["ess"])
    assert not np.allclose(strategy._path, steered)


@pytest.mark.parametrize("name", ["reps", "dreps"])
def test_the_path_reads_the_fresh_batch_not_the_reused_rollouts(name: str) -> None:
    """Reused rollouts come from earlier policies; their weighted mean would bias the path long."""
    from dreps_gym import reps_weights
    from dreps_gym.adaptation import advance_path

    strategy = make_strategy(name, np.zeros(3), np.eye(3), seed=2, variant="improved")
    for _ in range(3):
        thetas = strategy.ask(20)
        strategy.tell(thetas, multimodal_reward(thetas, default_optima(3)))
    old, path = strategy.policy, strategy._path.copy()
    thetas = strategy.ask(20)
    rewards = multimodal_reward(thetas, default_optima(3))
    info = strategy.tell(thetas, rewards)
    assert info["n_samples"] == 80  # the update itself used the reused rollouts
    fresh, _ = reps_weights(rewards, strategy.params["epsilon"])
    expected, _ = advance_path(path, fresh @ thetas - old.mean, old, 1.0 / float(fresh @ fresh))
    np.testing.assert_allclose(strategy._path, expected, rtol=1e-9, atol=1e-12)


def test_step_size_adaptation_converges_faster_on_a_sphere() -> None:
    """What it is for: REPS' fit cannot widen the distribution, CSA can (10-D sphere, 100 updates,
    median of three seeds)."""
    finals: dict[str, list[float]] = {"none": [], "csa": []}
    for step_size, seed in ((s, seed) for s in finals for seed in range(3)):
        strategy = make_strategy(
            "dreps", np.zeros(10), np.eye(10), seed=seed, n_reuse=80, step_size=step_size
        )
        for _ in range(100):
            thetas = strategy.ask(20)
            strategy.tell(thetas, sphere(thetas))
        finals[step_size].append(-sphere(strategy.mean[None])[0])
    assert np.median(finals["csa"]) < 0.5 * np.median(finals["none"])


def test_paper_variant_and_reps_default_have_no_step_size_adaptation() -> None:
    for name, params in (("reps", {}), ("dreps", {"variant": "paper"})):
        strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=0, **params)
        info = strategy.tell(thetas := strategy.ask(20), sphere(thetas))
        assert "step_size_factor" not in info
    with pytest.raises(ValueError, match="step_size"):
        make_strategy("dreps", np.zeros(2), np.eye(2), step_size="cumulative")


def test_the_path_is_saved_and_resumed_exactly(tmp_path: Path) -> None:
    whole = DREPS(gym.make(MULTIMODAL), n_rollouts=20, seed=3, n_reuse=80).learn(200)
    half = DREPS(gym.make(MULTIMODAL), n_rollouts=20, seed=3, n_reuse=80).learn(100)
    assert np.any(half.strategy._path != 0.0)
    half.save(tmp_path / "half.zip")
    resumed = DREPS.load(tmp_path / "half.zip", env=gym.make(MULTIMODAL))
    np.testing.assert_array_equal(resumed.strategy._path, half.strategy._path)
    resumed.learn(100, reset_num_timesteps=False)
    np.testing.assert_allclose(resumed.strategy.mean, whole.strategy.mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.strategy.cov, whole.strategy.cov, rtol=0, atol=1e-10)


def test_a_file_saved_before_step_size_adaptation_resumes_without_it(tmp_path: Path) -> None:
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=20, seed=1, n_reuse=80).learn(60)
    model.save(tmp_path / "new.zip")

    def forget_step_size(data: dict) -> None:
        del data["strategy"]["state"]["params"]["step_size"]

    older = _edited(
        tmp_path / "new.zip", tmp_path / "old.zip", forget_step_size, strategy__step_size_path=None
    )
    restored = DREPS.load(older, env=gym.make(MULTIMODAL))
    assert restored.strategy.params["step_size"] == "none"
    np.testing.assert_array_equal(restored.strategy._path, np.zeros(2))
    restored.learn(20, reset_num_timesteps=False)
    with pytest.raises(ValueError, match="step_size_path"):
        DREPS.load(
            _edited(tmp_path / "new.zip", tmp_path / "bad.zip", strategy__step_size_path=np.full(2, np.nan))
        )


def test_an_unbounded_reward_stops_the_run_at_the_step_size_cap(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """``reward = θ.sum()``: the path widens the distribution without end (it once reached std 8e151 and
    then a non-finite covariance). The cap (pycma's tolupsigma, 1e20 × the initial std) stops the run
    with a finite PD policy, says so in ``info``, the log and ``stopped``, and later tells learn nothing."""
    from trainers.strategies.restarts import TOLUPSIGMA

    strategy = make_strategy("dreps", np.zeros(2), np.eye(2), seed=0)
    with caplog.at_level("WARNING", logger="trainers.strategies.restarts"):
        for _ in range(3000):
            thetas = strategy.ask(20)
            info = strategy.tell(thetas, thetas.sum(axis=1))
            if info.get("stopped"):
                break
    assert info["stop"] == {"tolupsigma": TOLUPSIGMA} and strategy.stopped and strategy.n_updates < 1000
    assert "tolupsigma" in caplog.text and "stopped" in caplog.text
    std = np.sqrt(np.linalg.eigvalsh(strategy.cov))
    assert np.all(np.isfinite(strategy.mean)) and std[0] > 0 and TOLUPSIGMA < std[-1] < 10 * TOLUPSIGMA
    frozen = strategy.policy
    thetas = strategy.ask(20)
    later = strategy.tell(thetas, thetas.sum(axis=1))
    assert later["stopped"] and later["kl"] == 0.0 and strategy.policy is frozen
    model = DREPS(gym.make(MULTIMODAL), n_rollouts=20, seed=0)
    model.strategy = strategy
    model.save(tmp_path / "stopped.zip")
    assert DREPS.load(tmp_path / "stopped.zip", env=gym.make(MULTIMODAL)).strategy.stopped
