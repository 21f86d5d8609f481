"""``variant="paper"`` reproduces the paper's algorithm; the improved fit's defining properties."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dreps_gym import Gaussian
from dreps_gym.adaptation import PAPER_FIT, FitRule, covariance_rate
from envs.multimodal import default_optima, multimodal_reward
from trainers.strategies import make_strategy

GOLDEN = json.loads((Path(__file__).parent / "data" / "paper_variant_golden.json").read_text())["runs"]


def run(name: str, dim: int, seed: int, updates: int = 10, n: int = 20, **params: object) -> object:
    strategy = make_strategy(name, np.zeros(dim), np.eye(dim), seed=seed, **params)
    optima = default_optima(dim)
    for _ in range(updates):
        thetas = strategy.ask(n)
        strategy.tell(thetas, multimodal_reward(thetas, optima))
    return strategy


@pytest.mark.parametrize("key", sorted(GOLDEN))
def test_paper_variant_reproduces_main(key: str) -> None:
    """Policies after 10 updates captured before ``variant`` existed, reproduced to 1e-9.

    Not to the last bit: the reliability fixes (the KL interpolation lands strictly under
    the bound, scale-aware eigenvalue floors) move the paper's numbers by up to ~1e-10 after 10 updates.
    """
    task, name, seed = key.split("/")
    strategy = run(name, int(task.rstrip("d")), int(seed), variant="paper")
    np.testing.assert_allclose(strategy.mean, GOLDEN[key]["mean"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(strategy.cov, GOLDEN[key]["cov"], rtol=1e-9, atol=1e-9)


def weighted_batch(seed: int = 0, n: int = 40, dim: int = 4) -> tuple[np.ndarray, np.ndarray, Gaussian]:
    rng = np.random.default_rng(seed)
    policy = Gaussian(rng.normal(size=dim), np.diag(rng.uniform(0.5, 2.0, size=dim)))
    weights = rng.dirichlet(np.full(n, 0.3))
    return policy.sample(n, rng), weights, policy


def test_paper_fit_is_the_wmle() -> None:
    thetas, weights, policy = weighted_batch()
    fitted = PAPER_FIT.fit(thetas, weights, policy)
    reference = Gaussian.fit(thetas, weights)
    np.testing.assert_allclose(fitted.mean, reference.mean, atol=1e-12)
    np.testing.assert_allclose(fitted.cov, reference.cov, atol=1e-12)


def test_old_centre_keeps_the_step_as_a_rank_one_term() -> None:
    """Σ' about the old mean = Σ_WMLE + ΔμΔμᵀ: the spread along the step the mean took is kept."""
    thetas, weights, policy = weighted_batch(1)
    wmle = PAPER_FIT.fit(thetas, weights, policy)
    about_old = FitRule(centre="old").fit(thetas, weights, policy)
    step = wmle.mean - policy.mean
    np.testing.assert_allclose(about_old.mean, wmle.mean, atol=1e-12)
    np.testing.assert_allclose(about_old.cov, wmle.cov + np.outer(step, step), atol=1e-12)


def test_ess_rate_steps_toward_the_fit_by_cma_rank_mu_rate() -> None:
    thetas, weights, policy = weighted_batch(2)
    about_old = FitRule(centre="old").fit(thetas, weights, policy)
    stepped = FitRule(centre="old", rate="ess").fit(thetas, weights, policy)
    n_eff, dim = 1.0 / float(weights @ weights), policy.dim
    rate = 2 * (n_eff - 2 + 1 / n_eff) / ((dim + 2) ** 2 + n_eff)
    assert covariance_rate(n_eff, dim) == pytest.approx(rate) and 0 < rate < 1
    np.testing.assert_allclose(stepped.cov, rate * about_old.cov + (1 - rate) * policy.cov, atol=1e-12)
    np.testing.assert_allclose(stepped.mean, about_old.mean, atol=1e-12)
    assert covariance_rate(1.0, dim) == 0.0  # one effective sample: the covariance stays
    assert covariance_rate(1e6, 2) == 1.0  # plenty of samples in 2-D: the full fit


def test_ess_rate_keeps_the_guard_a_safety_net_in_10d() -> None:
    """The defining failure: with the paper's fit in 10-D at N = 50 the guard interpolates almost every
    update; with the rate most updates pass on the first rung."""
    shares = {}
    for variant in ("paper", "improved"):
        strategy = make_strategy("reps", np.zeros(10), np.eye(10), seed=1, variant=variant, n_reuse=200)
        guards = []
        for _ in range(20):
            thetas = strategy.ask(50)
            guards.append(strategy.tell(thetas, -((thetas - 1.0) ** 2).sum(axis=1))["guard"])
        shares[variant] = guards.count("interpolate") / len(guards)
    assert shares["paper"] >= 0.9 and shares["improved"] <= 0.3


def test_fit_rule_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="centre"):
        FitRule(centre="middle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rate"):
        FitRule(rate="half")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="cov_rate"):
        make_strategy("dreps", np.zeros(2), np.eye(2), cov_rate=0.5)
    with pytest.raises(ValueError, match="variant"):
        make_strategy("dreps", np.zeros(2), np.eye(2), variant="better")
    with pytest.raises(ValueError, match="centre"):
        make_strategy("reps", np.zeros(2), np.eye(2), centre="middle")


@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_kl_bound_holds_after_every_improved_update(name: str) -> None:
    strategy = make_strategy(name, np.zeros(5), np.eye(5), seed=4, variant="improved")
    optima = default_optima(5)
    for _ in range(15):
        thetas = strategy.ask(30)
        info = strategy.tell(thetas, multimodal_reward(thetas, optima))
        assert info["kl"] <= strategy.params["epsilon"] * (1 + strategy.params["kl_tolerance"]) + 1e-12


def test_improved_dreps_without_clusters_equals_improved_reps() -> None:
    reps = run("reps", 3, 6, variant="improved")
    dreps = run("dreps", 3, 6, variant="improved", n_low=0, n_high=0)
    np.testing.assert_allclose(dreps.mean, reps.mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dreps.cov, reps.cov, rtol=1e-9, atol=1e-12)


def test_trainer_passes_the_variant_through() -> None:
    """The trainer forwards strategy keywords: ``variant="paper"`` there gives the paper's run too."""
    from trainers.trainer import EpisodicTrainer

    model = EpisodicTrainer(
        "dreps_gym/Multimodal2D-v0", strategy="dreps", n_rollouts=20, seed=0, variant="paper"
    )
    model.learn(10 * 20)
    np.testing.assert_allclose(model.strategy.mean, run("dreps", 2, 0, variant="paper").mean, atol=1e-12)
    assert model.strategy.fit_rule == PAPER_FIT


def test_a_state_saved_before_variants_resumes_as_the_paper() -> None:
    saved = run("dreps", 2, 1, updates=3)
    data, arrays = saved.get_state()
    del data["params"]["variant"], data["params"]["centre"], data["params"]["cov_rate"]
    resumed = make_strategy("dreps", np.zeros(2), np.eye(2))
    resumed.set_state(data, arrays)
    assert resumed.params["variant"] == "paper" and resumed.fit_rule == PAPER_FIT
