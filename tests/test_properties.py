"""Property test of the core's guarantees: ≥ 10,000 randomised updates on hostile input per CI run.

A seeded generator (not hypothesis: its per-example overhead would eat the time budget) draws the
strategy, D ∈ [1, 30], N ∈ [2, 200] (log-uniform, so most are small and the sweep stays fast), the
reward kind (heavy-tailed, tied, discrete, flat, one outlier, 1e±200-scaled), reuse on or off and every
documented value of every parameter, including ``low_shrinkage=0`` and ``kl_tolerance=0``. Every update
must keep a finite positive-definite policy whose KL from the previous one, recomputed independently
(eigendecompositions, not Cholesky factors), is within ε·(1 + kl_tolerance); deliberately invalid calls
must raise a ``ValueError`` naming their argument. Any other exception fails the test.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pytest

from trainers.strategies import make_strategy

TARGET_UPDATES = 10_000
UPDATES_PER_RUN = 5
SEED = 20261213
REWARD_KINDS = ("smooth", "heavy", "tied", "discrete", "flat", "outlier", "huge", "tiny")
INVALID_CALLS = ("nan_reward", "wrong_columns", "inf_theta", "bad_epsilon")


def eig_kl(new_mean, new_cov, old_mean, old_cov) -> float:
    """KL(new ‖ old) in old's eigenbasis: ½(tr M − log det M − D + |W δ|²), M = W Σ_new Wᵀ."""
    values, vectors = np.linalg.eigh(old_cov)
    whiten = vectors.T / np.sqrt(values)[:, None]
    inner = whiten @ new_cov @ whiten.T
    shift = whiten @ (new_mean - old_mean)
    inner_values = np.linalg.eigvalsh(0.5 * (inner + inner.T))
    return 0.5 * float(inner_values.sum() - np.log(inner_values).sum() - new_mean.size + shift @ shift)


def rewards_for(kind: str, thetas: np.ndarray, target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    base = -np.linalg.norm(thetas - target, axis=1)
    if kind == "heavy":
        return base + rng.standard_cauchy(len(base)) * 10.0 ** rng.uniform(-2, 3)
    if kind == "tied":
        return np.round(base, 0)
    if kind == "discrete":
        return (base > np.median(base)).astype(np.float64) + rng.integers(0, 2, len(base))
    if kind == "flat":
        return np.full(len(base), float(rng.normal()))
    if kind == "outlier":
        rewards = np.zeros(len(base))
        rewards[rng.integers(len(base))] = 10.0 ** rng.uniform(-5, 300) * rng.choice([-1.0, 1.0])
        return rewards
    if kind == "huge":
        return base * 1e200
    if kind == "tiny":
        return base * 1e-200
    return base


def random_params(name: str, n: int, rng: np.random.Generator) -> dict[str, Any]:
    pick = rng.choice
    params: dict[str, Any] = {
        "epsilon": float(pick([0.05, 0.5, 2.0])),
        "n_reuse": int(pick([0, n, 4 * n])),
        "reuse_weighting": str(pick(["mixture", "none"])),
        "kl_tolerance": float(pick([0.0, 0.1, 1.0])),
    }
    if name in ("ndreps", "dreps"):
        params.update(
            xi=float(pick([0.0, 5.0, 50.0])),
            nu_min=float(pick([0.0, 0.002, 0.1])),
            nu_split=str(pick(["paper", "equal"])),
            n_clusters=int(pick([1, 3, 6, 12])),
            n_low=int(pick([0, 1, 4])),
            selection=str(pick(["two-means", "fixed"])),
            rho=pick([None, 0.1, 10.0]),
            tau=float(pick([0.01, 0.1, 1.0])),
            max_backtracks=int(pick([0, 1, 4])),
            low_shrinkage=pick([0.0, 0.3, 1.0, None]),
        )
        params["rho"] = None if params["rho"] is None else float(params["rho"])
        params["low_shrinkage"] = None if params["low_shrinkage"] is None else float(params["low_shrinkage"])
    if name == "dreps":
        params.update(chi=pick([None, 0.0, 1.0]), n_high=int(pick([0, 1, 2])))
        params["chi"] = None if params["chi"] is None else float(params["chi"])
    return params


def invalid_call(kind: str, strategy, n: int) -> None:
    """One deliberately invalid tell; must raise a ValueError that names the argument."""
    thetas = strategy.ask(n)
    rewards = np.zeros(n)
    names = {"nan_reward": "rewards", "wrong_columns": "thetas", "inf_theta": "thetas"}
    expected = names.get(kind, "epsilon")
    try:
        if kind == "nan_reward":
            rewards[0] = np.nan
            strategy.tell(thetas, rewards)
        elif kind == "wrong_columns":
            strategy.tell(np.zeros((n, strategy.dim + 1)), rewards)
        elif kind == "inf_theta":
            thetas[0, 0] = np.inf
            strategy.tell(thetas, rewards)
        else:
            make_strategy(strategy.name, strategy.mean, strategy.cov, epsilon=-1.0)
    except ValueError as err:
        assert expected in str(err), f"{kind}: {err}"
        return
    raise AssertionError(f"{kind} was accepted")


def test_ten_thousand_hostile_updates() -> None:
    rng = np.random.default_rng(SEED)
    counts: Counter[str] = Counter()
    runs = 0
    while counts["updates"] < TARGET_UPDATES:
        runs += 1
        name = str(rng.choice(["reps", "ndreps", "dreps"]))
        dim = int(np.exp(rng.uniform(0.0, np.log(30.5))))
        n = int(np.exp(rng.uniform(np.log(2.0), np.log(200.5))))
        kind = str(rng.choice(REWARD_KINDS))
        params = random_params(name, n, rng)
        scale = 10.0 ** rng.uniform(-3, 3)
        strategy = make_strategy(name, rng.normal(size=dim), scale * np.eye(dim), seed=runs, **params)
        target = strategy.mean + 2.0 * np.sqrt(scale) * rng.normal(size=dim)
        bound = params["epsilon"] * (1.0 + params["kl_tolerance"])
        for _ in range(UPDATES_PER_RUN):
            old_mean, old_cov = strategy.mean, strategy.cov
            thetas = strategy.ask(n)
            info = strategy.tell(thetas, rewards_for(kind, thetas, target, rng))
            counts["updates"] += 1
            counts[f"guard={info['guard']}"] += 1
            finite = np.isfinite(strategy.mean).all() and np.isfinite(strategy.cov).all()
            counts["non_finite"] += not finite
            counts["non_pd"] += not (finite and np.linalg.eigvalsh(strategy.cov)[0] > 0.0)
            kl = eig_kl(strategy.mean, strategy.cov, old_mean, old_cov) if finite else np.inf
            counts["kl_over_bound"] += not kl <= bound * (1.0 + 1e-7) + 1e-12
            counts["reported_kl_over_bound"] += not info["kl"] <= bound
        if runs % 7 == 0:
            invalid_call(INVALID_CALLS[(runs // 7) % len(INVALID_CALLS)], strategy, n)
            counts["invalid_calls_refused"] += 1
    print(dict(sorted(counts.items())), f"runs={runs}")
    assert counts["updates"] >= TARGET_UPDATES
    assert counts["non_finite"] == counts["non_pd"] == 0
    assert counts["kl_over_bound"] == counts["reported_kl_over_bound"] == 0
    assert counts["invalid_calls_refused"] >= 250


#: Unbounded rewards: a slope that never ends, and one that grows exponentially until float64 saturates.
UNBOUNDED = {
    "linear": lambda thetas: thetas.sum(axis=1),
    "exponential": lambda thetas: np.exp(np.clip(thetas.sum(axis=1), -700.0, 700.0)),
}
UNBOUNDED_STRATEGIES = (
    ("dreps", {}),
    ("ndreps", {}),
    ("dreps", {"epsilon": 3.0}),
    ("reps", {"variant": "improved", "restarts": 20}),
)


@pytest.mark.parametrize("reward", sorted(UNBOUNDED))
@pytest.mark.parametrize(("name", "params"), UNBOUNDED_STRATEGIES)
def test_unbounded_rewards_keep_a_finite_pd_policy_for_3000_updates(
    reward: str, name: str, params: dict[str, Any]
) -> None:
    """The step-size path widens the distribution on an endless slope; the tolupsigma cap stops the run
    (restarting it while restarts are left) long before any number leaves float64."""
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=3, **params)
    bound = strategy.params["epsilon"] * (1.0 + strategy.params["kl_tolerance"])
    stops = Counter()
    for _ in range(3000):
        old_mean, old_cov = strategy.mean, strategy.cov
        thetas = strategy.ask(20)
        info = strategy.tell(thetas, UNBOUNDED[reward](thetas))
        assert np.isfinite(strategy.mean).all() and np.isfinite(strategy.cov).all()
        assert np.linalg.eigvalsh(strategy.cov)[0] > 0.0
        for reason in info["stop"] or [""]:  # the reasons this tell stopped the run ({}: none)
            stops[reason] += 1
        if not info.get("restarted"):  # a restart jumps back to the initial distribution by design
            assert eig_kl(strategy.mean, strategy.cov, old_mean, old_cov) <= bound * (1.0 + 1e-7) + 1e-12
            assert info["kl"] <= bound
    if reward == "linear":  # the slope never ends: the cap stopped the run (or restarted it)
        assert stops["tolupsigma"] >= 1 and set(stops) <= {"", "tolupsigma"}
        assert strategy.stopped or strategy.restarts_done == stops["tolupsigma"]
        assert np.sqrt(np.linalg.eigvalsh(strategy.cov)[-1]) <= 1e21
