"""A primal active-set Newton method for small smooth convex problems under linear inequalities.

The DREPS dual has at most a handful of multipliers, an analytic Hessian and only linear constraints
(bounds, Λ ≥ δ, the curvature row). A general-purpose solver spends most of its time in overhead on a
problem this size; Newton steps restricted to the working set converge in a few iterations, and the
optimum usually has ν on its floor and ω at zero, which an active set captures exactly.

A gradient or Hessian with inf or NaN entries (the dual overflows when a sample lies absurdly far from
the policy) ends the solve with ``converged=False`` before it reaches LAPACK, whose least-squares
routine can loop forever on such input; the caller then falls back.

The work of one solve is bounded: at most ``max_evaluations`` objective calls, line-search trials
included. A well-posed dual needs 5 (median) to ~30; one reward far above the others (10¹⁵⁰ among
rewards of order 1) leaves an almost flat, unbounded direction along which Newton steps of 10¹¹ are cut
back sixty halvings at a time, a thousand times per solve. Such a solve stops with
:data:`EVALUATION_LIMIT`, and the caller falls back as for a non-finite Hessian.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.linalg.lapack import dgesv as _gesv

#: ``x ↦ (value, gradient, Hessian)``; the value may be ``inf`` outside the domain.
Objective = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray]]
_ARMIJO = 1e-4
_ACTIVE_TOL = 1e-12
#: The message of a solve stopped by a non-finite gradient or Hessian.
NON_FINITE = "non-finite gradient or Hessian"
#: The message of a solve stopped by its evaluation budget.
EVALUATION_LIMIT = "evaluation limit reached"
#: Objective calls one solve may make (see the module docstring).
MAX_EVALUATIONS = 60
#: The message of a solve ended by its caller's ``stop`` test.
STOPPED = "stopped by the caller's test"


class _BudgetExhaustedError(Exception):
    """The evaluation budget ran out (raised by the counting objective, caught by the solver)."""


def _counted(objective: Objective, budget: int) -> Objective:
    calls = [0]

    def counted(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        calls[0] += 1
        if calls[0] > budget:
            raise _BudgetExhaustedError
        return objective(x)

    return counted


class _WorkingSystem:
    """The KKT system of one working set, ``[[H, −Rᵀ], [R, 0]]``, whose constraint blocks stay in place
    while the set does: a Newton iteration only writes the Hessian (with its ridge) and the gradient."""

    def __init__(self, size: int, rows: np.ndarray) -> None:
        k = rows.shape[0]
        self.size = size
        self.matrix = np.zeros((size + k, size + k))
        self.matrix[:size, size:], self.matrix[size:, :size] = -rows.T, rows
        self.rhs = np.zeros(size + k)
        self.diagonal = np.arange(size) * (size + k + 1)  # flat indices of the Hessian block's diagonal

    def step(self, hessian: np.ndarray, gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Newton step Δ and multipliers λ of ``min ½ΔᵀHΔ + gᵀΔ s.t. rows·Δ = 0``, with H ridged by
        1e-12 of its trace (at least 1e-12) so that a flat direction still has a step."""
        n, matrix = self.size, self.matrix
        matrix[:n, :n] = hessian
        matrix.flat[self.diagonal] += 1e-12 * max(1.0, float(hessian.trace()))
        np.negative(gradient, out=self.rhs[:n])
        _, _, solution, info = _gesv(matrix, self.rhs)  # LAPACK directly: at most ~12 × 12
        if info != 0 or not np.isfinite(solution).all():  # singular: the minimum-norm step (finite input)
            solution = np.linalg.lstsq(matrix, self.rhs, rcond=None)[0]
        return solution[:n], solution[n:]


def _finite_derivatives(gradient: np.ndarray, hessian: np.ndarray) -> bool:
    """False if any entry is inf or NaN, both of which survive a sum (a sum overflowing from finite
    entries near 1e308 also counts as non-finite: no Newton step could be trusted there)."""
    return math.isfinite(float(gradient.sum()) + float(hessian.sum()))


def minimize_active_set(
    objective: Objective,
    start: np.ndarray,
    rows: np.ndarray,
    bounds: np.ndarray,
    max_iter: int = 100,
    tol: float = 1e-11,
    released: Sequence[int] = (),
    max_evaluations: int = MAX_EVALUATIONS,
    stop: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, bool, str]:
    """Minimise ``objective`` subject to ``rows @ x ≥ bounds`` from a feasible ``start``.

    Returns ``(x, converged, message)``. ``objective`` returns the value, gradient and Hessian, which
    must be positive semi-definite (a small ridge is added); returning all three at once lets it share
    the work, and the Hessian is needed at every accepted point.

    The working set starts as the constraints active at ``start`` except those in ``released``: rows
    the optimum is expected to leave, which would otherwise cost one solve before they are dropped (a
    released row the step would cross is blocked and enters the working set as usual).

    After ``max_evaluations`` objective calls the solve stops at its last accepted point with
    :data:`EVALUATION_LIMIT`; at the first accepted point where ``stop(point)`` is true it stops with
    :data:`STOPPED` (a caller that will discard any solution past some point need not polish one).
    """
    point = np.asarray(start, dtype=np.float64).copy()
    accepted = [point]
    try:
        counted = _counted(objective, max_evaluations)
        return _minimize(counted, point, rows, bounds, max_iter, tol, released, accepted, stop)
    except _BudgetExhaustedError:
        return accepted[-1], False, EVALUATION_LIMIT


def _minimize(
    objective: Objective,
    point: np.ndarray,
    rows: np.ndarray,
    bounds: np.ndarray,
    max_iter: int,
    tol: float,
    released: Sequence[int],
    accepted: list[np.ndarray],
    stop: Callable[[np.ndarray], bool] | None,
) -> tuple[np.ndarray, bool, str]:
    product = rows @ point
    if (product < bounds - 1e-9 * (1.0 + np.abs(bounds))).any():
        return point, False, "infeasible start"
    active = np.flatnonzero(product - bounds <= _ACTIVE_TOL * (1.0 + np.abs(bounds)))
    released_rows = set(released)
    working = [int(row) for row in active if row not in released_rows]
    value, gradient, curvature = objective(point)
    system = _WorkingSystem(point.size, rows[working])
    for _ in range(max_iter):
        if not _finite_derivatives(gradient, curvature):
            return point, False, NON_FINITE
        step, multipliers = system.step(curvature, gradient)
        decrement = -float(gradient @ step)
        if decrement <= tol * (1.0 + abs(value)):
            if not working or multipliers.min() >= -1e-10:
                return point, True, "converged"
            working.pop(int(np.argmin(multipliers)))
            system = _WorkingSystem(point.size, rows[working])
            continue
        point, (value, gradient, curvature), blocking = _line_search(
            objective, point, (value, gradient, curvature), step, rows, bounds, working
        )
        accepted.append(point)
        if blocking is not None:
            working.append(blocking)
            system = _WorkingSystem(point.size, rows[working])
        if stop is not None and stop(point):
            return point, False, STOPPED
    return point, False, "iteration limit reached"


def _line_search(
    objective: Objective,
    point: np.ndarray,
    evaluation: tuple[float, np.ndarray, np.ndarray],
    step: np.ndarray,
    rows: np.ndarray,
    bounds: np.ndarray,
    working: list[int],
) -> tuple[np.ndarray, tuple[float, np.ndarray, np.ndarray], int | None]:
    """Backtracking Armijo search along ``step``, capped at the first constraint it would cross."""
    rate = rows @ step
    approaching = rate < 0.0
    approaching[working] = False
    cap, blocking = 1.0, None
    if approaching.any():
        slack = rows @ point - bounds
        limits = np.full(rate.size, np.inf)
        limits[approaching] = -slack[approaching] / rate[approaching]
        first = int(np.argmin(limits))
        if limits[first] < 1.0:
            cap, blocking = max(float(limits[first]), 0.0), first
    length = cap
    value, gradient = evaluation[0], evaluation[1]
    slope = float(gradient @ step)
    for _ in range(60):
        candidate = point + length * step
        trial = objective(candidate)
        if math.isfinite(trial[0]) and trial[0] <= value + _ARMIJO * length * slope:
            return candidate, trial, blocking if length == cap else None
        length *= 0.5
    return point, evaluation, None
