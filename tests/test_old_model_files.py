"""Model files written by dreps-gym 0.1.0, before the strategies moved into ``trainers/strategies/``.

The files (``tests/data/models_v0_1_0``, 30 rollouts of N = 10 on the 2-D task, seed 3) name their
strategy class by its old module path (``trainers.strategies:DREPS``, ``trainers.cmaes:CMAES``); they must
still load into today's classes, resume exactly where they stopped, and go on training.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trainers import EpisodicTrainer

DATA = Path(__file__).parent / "data" / "models_v0_1_0"
EXPECTED = json.loads((DATA / "expected.json").read_text(encoding="utf-8"))
ENV = "dreps_gym/Multimodal2D-v0"


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_old_file_loads_and_resumes(name: str) -> None:
    if name == "cmaes":
        pytest.importorskip("cma")
    expected = EXPECTED[name]
    assert expected["class"].partition(":")[0] in ("trainers.strategies", "trainers.cmaes")  # the old paths
    model = EpisodicTrainer.load(DATA / f"{name}.zip", env=ENV)
    assert model.num_timesteps == 30
    np.testing.assert_array_equal(model.strategy.mean, expected["mean_after_load"])
    model.learn(20, reset_num_timesteps=False)
    assert model.num_timesteps >= 50  # whole batches (CMA-ES: its population of 6)
    assert np.all(np.isfinite(model.strategy.mean)) and np.all(np.isfinite(model.strategy.cov))
    np.linalg.cholesky(model.strategy.cov)


@pytest.mark.parametrize("name", ["reps", "random"])
def test_old_file_continues_bit_for_bit(name: str) -> None:
    """Strategies whose update did not change since 0.1.0 continue exactly as 0.1.0 did."""
    model = EpisodicTrainer.load(DATA / f"{name}.zip", env=ENV).learn(20, reset_num_timesteps=False)
    np.testing.assert_allclose(model.strategy.mean, EXPECTED[name]["mean_after_20_more"], rtol=0, atol=1e-12)
