"""Log-sum-exp and softmax for 1-D arrays, without scipy's array-API dispatch.

The duals call these hundreds of times per update on arrays of a few hundred entries, where scipy's
generic versions spend more time dispatching than computing.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dtrtrs as _trtrs


def logsumexp(values: np.ndarray) -> float:
    """``log Σ exp(values)`` computed stably (shifted by the maximum)."""
    top = float(values.max())
    if not np.isfinite(top):
        return top
    return top + float(np.log(np.exp(values - top).sum()))


def logsumexp_rows(values: np.ndarray) -> np.ndarray:
    """``log Σ_j exp(values[i, j])`` for each row i, computed stably."""
    top = values.max(axis=1)
    return top + np.log(np.exp(values - top[:, None]).sum(axis=1))


def softmax(values: np.ndarray) -> np.ndarray:
    """``exp(values) / Σ exp(values)`` computed stably."""
    shifted = np.exp(values - values.max())
    return shifted / shifted.sum()


def solve_lower(lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``L⁻¹ rhs`` for a lower-triangular ``L`` straight through LAPACK's ``trtrs``.

    ``scipy.linalg.solve_triangular`` spends tens of microseconds validating its arguments, more than
    the solve itself for the 2–20-dimensional policies here; our factors are already checked.
    """
    solution, info = _trtrs(lower, rhs, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"triangular solve failed (LAPACK info {info})")
    return solution
