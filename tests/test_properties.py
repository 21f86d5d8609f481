"""Property test: ≥ 1,000 random updates on hostile inputs never produce a NaN or non-PD policy."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trainers.strategies import make_strategy

UPDATES_PER_EXAMPLE = 4
EXAMPLES = 260  # 260 × 4 = 1,040 updates


def hostile_rewards(kind: str, thetas: np.ndarray, rng: np.random.Generator, scale: float) -> np.ndarray:
    base = -np.linalg.norm(thetas - 1.0, axis=1)
    if kind == "flat":
        return np.full(len(thetas), -3.0)
    if kind == "outlier":
        rewards = np.zeros(len(thetas))
        rewards[rng.integers(len(thetas))] = scale
        return rewards
    return scale * (base + 0.1 * rng.standard_normal(len(thetas)))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["reps", "ndreps", "dreps"]),
    kind=st.sampled_from(["flat", "outlier", "scaled"]),
    reward_scale=st.sampled_from([1e-8, 1.0, 1e8]),
    cov_scale=st.sampled_from([1e-6, 1.0, 1e6]),
    dim=st.integers(1, 6),
    n=st.integers(3, 40),
    seed=st.integers(0, 2**16),
)
def test_updates_never_break_the_policy(name, kind, reward_scale, cov_scale, dim, n, seed) -> None:
    rng = np.random.default_rng(seed)
    strategy = make_strategy(name, rng.normal(size=dim), cov_scale * np.eye(dim), seed=seed, n_reuse=2 * n)
    for _ in range(UPDATES_PER_EXAMPLE):
        thetas = strategy.ask(n)
        info = strategy.tell(thetas, hostile_rewards(kind, thetas, rng, reward_scale))
        assert np.all(np.isfinite(strategy.mean)) and np.all(np.isfinite(strategy.cov))
        assert np.linalg.eigvalsh(strategy.cov)[0] > 0.0
        assert np.isfinite(info["kl"]) and info["kl"] <= 0.5 * (1 + strategy.params["kl_tolerance"]) + 1e-9
