"""Model files of restarting strategies written before the restart controller still load and continue.

``tests/data/restarts_v1/`` holds two model files written by the code before restarts became a
controller wrapping any strategy: a DREPS with ``restarts=3`` after one restart (600 rollouts of
``QuadEnv``, seed 3) and a pycma CMA-ES with ``restarts=2`` after one restart (``QuadEnv(dim=3)``,
seed 4). The numbers below are what that code gave after loading each file and training on; each
continuation crosses one more restart, so the restart itself (population growth, reuse, the initial
distribution) is checked against the old code too, not only the updates between restarts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_trainer import QuadEnv

from trainers import EpisodicTrainer

DATA = Path(__file__).parent / "data" / "restarts_v1"

#: name -> (dimension, rollouts trained after loading, restarts done and batch size when loaded, then
#: restarts done, batch size, timesteps, mean and covariance after training, as the old code gave them)
BEFORE = {
    "dreps": (
        2, 200, (1, 20, 600), (2, 40, 820),
        [0.40026852195181767, 0.3738784700066416],
        [1.7894722606686286, 0.2180897170734777, 0.2180897170734777, 2.090376964934712],
    ),
    "cmaes": (
        3, 1200, (1, 14, 763), (2, 28, 1981),
        [1.5711656110076269, 1.5023646578543706, 1.5568900044923095],
        [
            0.02563416966954776, -0.0020984716473812556, -0.002731987411396548,
            -0.0020984716473812556, 0.03232255715412812, 0.0030246374826077196,
            -0.002731987411396548, 0.0030246374826077196, 0.033618829164174316,
        ],
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_a_restarting_model_file_from_before_the_controller_continues_with_the_same_numbers(
    name: str,
) -> None:
    if name == "cmaes":
        pytest.importorskip("cma")
    dim, steps, loaded, after, mean, cov = BEFORE[name]
    model = EpisodicTrainer.load(DATA / f"{name}_restarting.zip", env=QuadEnv(dim=dim))
    strategy = model.strategy
    assert (strategy.restarts_done, strategy.batch_size, model.num_timesteps) == loaded  # type: ignore[attr-defined]
    model.learn(steps, reset_num_timesteps=False)
    assert (strategy.restarts_done, strategy.batch_size, model.num_timesteps) == after  # type: ignore[attr-defined]
    assert not strategy.stopped  # type: ignore[attr-defined]
    np.testing.assert_array_equal(strategy.mean, mean)
    np.testing.assert_array_equal(np.asarray(strategy.cov).ravel(), cov)
