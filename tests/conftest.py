"""Shared fixtures: the paper's 2-D task and a batch drawn from the initial policy."""

from __future__ import annotations

import os

# The core's small dense solves gain nothing from BLAS threads and lose a lot to their contention on a
# 2-core machine (measured 3-8x slower); set before numpy is imported, inherited by worker processes.
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

import warnings
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

from dreps_gym import Gaussian
from envs.multimodal import default_optima, multimodal_reward

#: In CI a skip for a missing module of an installed extra fails (tests/ci_skips.py); pytester runs it.
pytest_plugins = ("ci_skips", "pytester")


@pytest.fixture
def policy() -> Gaussian:
    return Gaussian(np.zeros(2), np.eye(2))


@pytest.fixture
def batch(policy: Gaussian) -> tuple[np.ndarray, np.ndarray]:
    thetas = policy.sample(100, np.random.default_rng(0))
    return thetas, multimodal_reward(thetas, default_optima())


@pytest.fixture
def error_line(capsys: pytest.CaptureFixture[str]) -> Callable[[], str]:
    """Reads what the command line printed on stderr since the last read: exactly one line, no traceback."""

    def read() -> str:
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        return err.strip()

    return read


def assert_passes_env_checkers(env: gym.Env) -> None:
    """Gymnasium's and SB3's env checkers, silencing only their advice about normalised Box actions."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
            warnings.filterwarnings("ignore", message=".*alternative render modes.*")
            gym_check_env(env)
            sb3_check_env(env, warn=True)
    finally:
        env.close()
