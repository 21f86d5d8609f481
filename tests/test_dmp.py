"""The batched DMP: closed-form integration, straight-line initialisation, fitting, and a reference check
against movement_primitives (used here only as an independent implementation of the same equations)."""

from __future__ import annotations

import numpy as np
import pytest

from envs.dmp import DMP


@pytest.fixture(scope="module")
def dmp() -> DMP:
    return DMP(n_dofs=2, n_basis=10, execution_time=2.0, dt=0.01)


def _random_weights(n: int, dofs: int = 2, basis: int = 10, scale: float = 200.0) -> np.ndarray:
    return np.random.default_rng(3).normal(scale=scale, size=(n, dofs, basis))


def test_shapes_and_constants(dmp: DMP) -> None:
    out = dmp.rollout(_random_weights(5), np.zeros(2), np.ones(2))
    for arr in (out.positions, out.velocities, out.accelerations):
        assert arr.shape == (5, 201, 2)
    assert dmp.alpha_z == 25.0 and dmp.beta_z == pytest.approx(25.0 / 4)
    assert dmp.phase(np.array([2.0]))[0] == pytest.approx(0.01)  # default alpha_x: 1 % phase at the end


def test_closed_form_matches_stepwise_euler(dmp: DMP) -> None:
    weights = _random_weights(4)
    start, goal = np.array([0.1, -0.3]), np.array([0.7, 0.2])
    fast = dmp.rollout(weights, start, goal)
    slow = dmp.integrate_stepwise(weights, start, goal)
    np.testing.assert_allclose(fast.positions, slow.positions, atol=1e-10)
    np.testing.assert_allclose(fast.velocities, slow.velocities, atol=1e-9)
    np.testing.assert_allclose(fast.accelerations, slow.accelerations, atol=1e-8)


def test_batch_rows_are_independent(dmp: DMP) -> None:
    weights = _random_weights(3)
    batch = dmp.positions(weights, np.zeros(2), np.ones(2))
    single = dmp.positions(weights[1], np.zeros(2), np.ones(2))
    np.testing.assert_allclose(batch[1], single[0], atol=1e-12)


def test_zero_weights_give_the_straight_line(dmp: DMP) -> None:
    start, goal = np.array([0.2, -0.4]), np.array([0.9, 0.5])
    path = dmp.positions(np.zeros((2, 10)), start, goal)[0]
    direction = (goal - start) / np.linalg.norm(goal - start)
    offsets = path - start
    lateral = offsets[:, 0] * direction[1] - offsets[:, 1] * direction[0]
    assert np.max(np.abs(lateral)) < 1e-12
    along = offsets @ direction
    assert np.all(np.diff(along) >= -1e-12)  # monotone, no overshoot
    np.testing.assert_allclose(path[-1], goal, atol=2e-3)


def test_fit_reproduces_a_demonstration() -> None:
    dmp = DMP(n_dofs=7, n_basis=12, execution_time=4.0, dt=0.02)
    s = np.linspace(0.0, 1.0, 401)
    smooth = 10 * s**3 - 15 * s**4 + 6 * s**5
    demo = 0.3 * np.sin(2 * np.pi * smooth[:, None] + np.arange(7)) * smooth[:, None] + np.arange(7) * 0.1
    weights = dmp.fit(demo, dt=0.01)  # the demo lasts 4 s too, at a finer step
    assert weights.shape == (7, 12)
    replay = dmp.positions(weights, demo[0], demo[-1])[0]
    np.testing.assert_allclose(replay, demo[::2], atol=5e-3)


def test_fit_rejects_bad_demonstrations(dmp: DMP) -> None:
    with pytest.raises(ValueError, match="demo_positions"):
        dmp.fit(np.zeros((10, 3)), dt=0.01)
    bad = np.zeros((10, 2))
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        dmp.fit(bad, dt=0.01)


def test_wrong_weight_shape_is_refused(dmp: DMP) -> None:
    with pytest.raises(ValueError, match="weights must have shape"):
        dmp.rollout(np.zeros((3, 10)), np.zeros(2), np.ones(2))


def test_agrees_with_movement_primitives_euler(dmp: DMP) -> None:
    """Same equations (unscaled forcing term, phase centres, 0.8 overlap, 1 ms Euler): same numbers."""
    mp_dmp = pytest.importorskip("movement_primitives.dmp")
    weights = _random_weights(1)[0]
    start, goal = np.array([0.0, 0.3]), np.array([1.0, -0.2])
    reference = mp_dmp.DMP(2, execution_time=2.0, dt=0.01, n_weights_per_dim=10, int_dt=0.001)
    reference.configure(start_y=start, goal_y=goal)
    reference.forcing_term.weights_[:] = weights
    np.testing.assert_allclose(reference.forcing_term.centers, dmp.centers, rtol=1e-12)
    np.testing.assert_allclose(reference.forcing_term.widths, dmp.widths, rtol=1e-12)
    _, expected = reference.open_loop(step_function="euler")
    np.testing.assert_allclose(dmp.positions(weights, start, goal)[0], expected, atol=1e-9)
