"""Log-sum-exp, softmax and thin LAPACK wrappers for the small arrays of the core.

The duals call these hundreds of times per update on arrays of a few hundred entries, where scipy's
generic versions spend more time dispatching than computing. Every wrapper around an iterative LAPACK
routine (eigenvalues, least squares) checks its input is finite first: those routines may loop forever
on inf or NaN, inside LAPACK where no signal interrupts them.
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


def within_range(values: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """``(v, min v, max v, factor)`` with ``values = factor · v`` and ``max v − min v`` finite.

    ``factor`` is 1 (and ``v`` is ``values`` itself) unless the range of ``values`` overflows float64
    (rewards of ±1.7e308), in which case ``v = values / max|values|``: the callers normalise by the
    range, and an infinite range would turn every normalised value into 0 or NaN.
    """
    lowest, highest = float(values.min()), float(values.max())
    if np.isfinite(highest - lowest):
        return values, lowest, highest, 1.0
    factor = max(abs(lowest), abs(highest))
    return values / factor, lowest / factor, highest / factor, factor


def mean_of(values: np.ndarray) -> float:
    """The mean of ``values``, also when their sum overflows float64 (then computed on scaled values)."""
    factor = float(np.abs(values).max())
    if factor * values.size < np.finfo(np.float64).max:
        return float(values.mean())
    return float((values / factor).mean()) * factor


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


def all_finite(array: np.ndarray) -> bool:
    """True when no entry is inf or NaN (the sum of a finite array may overflow, so test the entries)."""
    return bool(np.isfinite(array).all())


def require_finite(matrix: np.ndarray, what: str) -> None:
    """Refuse a non-finite ``matrix`` before it reaches an iterative LAPACK routine that could hang."""
    if not all_finite(matrix):
        raise ValueError(f"{what} is not finite (inf or NaN): the inputs are beyond float64's range")


def symmetric_eigenvalues(matrix: np.ndarray, what: str = "matrix") -> np.ndarray:
    """Ascending eigenvalues of a symmetric matrix, through LAPACK's ``syevd`` (numpy's if it fails).

    Twice as fast as ``numpy.linalg.eigvalsh`` at 20 × 20, for the same reason as above. A non-finite
    ``matrix`` raises ``ValueError`` (naming ``what``) instead of reaching LAPACK.
    """
    require_finite(matrix, what)
    eigenvalues, _, info = _syevd(matrix, compute_v=0, lower=1)
    if info != 0:
        return np.linalg.eigvalsh(matrix)
    return eigenvalues


def symmetric_eigh(matrix: np.ndarray, what: str = "matrix") -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues and eigenvectors of a symmetric matrix, after the finiteness check."""
    require_finite(matrix, what)
    return np.linalg.eigh(matrix)
