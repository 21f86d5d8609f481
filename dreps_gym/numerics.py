"""Log-sum-exp and softmax for 1-D arrays, without scipy's array-API dispatch.

The duals call these hundreds of times per update on arrays of a few hundred entries, where scipy's
generic versions spend more time dispatching than computing.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf as _potrf
from scipy.linalg.lapack import dsyevd as _syevd
from scipy.linalg.lapack import dtrtrs as _trtrs


def shifted_exp(values: np.ndarray) -> tuple[float, np.ndarray, float]:
    """``(m, exp(values − m), Σ exp(values − m))`` with ``m = max values``: the stable core of a
    log-sum-exp (``m + log Σ``) and a softmax (``exp(values − m)/Σ``), for callers that need both."""
    top = float(values.max())
    shifted = np.exp(values - top)
    return top, shifted, float(shifted.sum())


def logsumexp(values: np.ndarray) -> float:
    """``log Σ exp(values)`` computed stably (shifted by the maximum)."""
    if not np.isfinite(values.max()):
        return float(values.max())
    top, _, total = shifted_exp(values)
    return top + float(np.log(total))


def logsumexp_rows(values: np.ndarray) -> np.ndarray:
    """``log Σ_j exp(values[i, j])`` for each row i, computed stably."""
    top = values.max(axis=1)
    return top + np.log(np.exp(values - top[:, None]).sum(axis=1))


def softmax(values: np.ndarray) -> np.ndarray:
    """``exp(values) / Σ exp(values)`` computed stably."""
    _, shifted, total = shifted_exp(values)
    return shifted / total


def solve_lower(lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``L⁻¹ rhs`` for a lower-triangular ``L`` straight through LAPACK's ``trtrs``.

    ``scipy.linalg.solve_triangular`` spends tens of microseconds validating its arguments, more than
    the solve itself for the 2–20-dimensional policies here; our factors are already checked.
    """
    solution, info = _trtrs(lower, rhs, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"triangular solve failed (LAPACK info {info})")
    return solution


def cholesky_lower(matrix: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of a symmetric matrix through LAPACK's ``potrf``; None unless PD and finite.

    ``numpy.linalg.cholesky`` costs four times as much on the 20 × 20 matrices here, most of it in
    argument handling, and raising to signal "not positive definite" would cost more still.
    """
    factor, info = _potrf(matrix, lower=1, clean=1)
    diagonal = factor.diagonal()
    if info != 0 or not (diagonal.min() > 0.0 and diagonal.max() < np.inf):  # NaN fails both
        return None
    return factor


def symmetric_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues of a symmetric matrix, through LAPACK's ``syevd`` (numpy's if it fails).

    Twice as fast as ``numpy.linalg.eigvalsh`` at 20 × 20, for the same reason as above.
    """
    eigenvalues, _, info = _syevd(matrix, compute_v=0, lower=1)
    if info != 0:
        return np.linalg.eigvalsh(matrix)
    return eigenvalues
