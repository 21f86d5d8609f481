"""Shared fixtures: the paper's 2-D task and a batch drawn from the initial policy."""

from __future__ import annotations

import numpy as np
import pytest

from dreps_gym import Gaussian
from envs.multimodal import default_optima, multimodal_reward


@pytest.fixture
def policy() -> Gaussian:
    return Gaussian(np.zeros(2), np.eye(2))


@pytest.fixture
def batch(policy: Gaussian) -> tuple[np.ndarray, np.ndarray]:
    thetas = policy.sample(100, np.random.default_rng(0))
    return thetas, multimodal_reward(thetas, default_optima())
