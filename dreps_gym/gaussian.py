"""Full-covariance Gaussian policies: sampling, densities, closed-form KL and weighted ML fits.

Every quantity REPS and DREPS need from a policy (log-densities of samples, KL between two policies,
the WMLE update) lives here, computed from one cached Cholesky factor so that no caller ever inverts
a covariance itself.
"""

from __future__ import annotations

import numpy as np

from dreps_gym.numerics import cholesky_lower, solve_lower
from dreps_gym.validation import as_matrix, as_vector, check_weights

_LOG_2PI = float(np.log(2.0 * np.pi))
#: Eigenvalue floor of a fitted covariance, relative to its largest eigenvalue.
DEFAULT_EIG_FLOOR = 1e-10


class Gaussian:
    """N(mean, cov) over D parameters, validated and immutable in spirit (arrays are read-only copies)."""

    __slots__ = ("_chol", "_log_det", "cov", "mean")

    def __init__(self, mean: np.ndarray, cov: np.ndarray) -> None:
        mean_arr = as_vector(mean, "mean")
        cov_arr = as_matrix(cov, "cov", mean_arr.size)
        if np.abs(cov_arr - cov_arr.T).max() > 1e-8 * np.abs(cov_arr).max():
            raise ValueError("cov must be symmetric")
        self._assign(mean_arr, cov_arr)

    @classmethod
    def _from_arrays(cls, mean: np.ndarray, cov: np.ndarray, chol: np.ndarray | None = None) -> Gaussian:
        """A Gaussian from float64 arrays the core computed itself, skipping the input checks.

        The updates build several Gaussians each and the checks would cost more than the maths; a
        non-PD ``cov`` is still refused. The arrays are frozen, so callers pass arrays they own (or
        ones already frozen). ``chol``, when given, must be ``cov``'s Cholesky factor.
        """
        instance = cls.__new__(cls)
        instance._assign(mean, cov, chol)
        return instance

    def _assign(self, mean: np.ndarray, cov: np.ndarray, chol: np.ndarray | None = None) -> None:
        if chol is None:
            cov = 0.5 * (cov + cov.T)
            chol = cholesky_lower(cov)
            if chol is None:
                raise ValueError("cov must be positive definite (its Cholesky factorisation failed)")
        for arr in (mean, cov, chol):
            arr.setflags(write=False)
        self.mean, self.cov, self._chol = mean, cov, chol
        self._log_det = 2.0 * float(np.log(chol.diagonal()).sum())

    # ------------------------------------------------------------------ basic properties
    @property
    def dim(self) -> int:
        return int(self.mean.size)

    @property
    def chol(self) -> np.ndarray:
        """Lower Cholesky factor L with cov = L Lᵀ."""
        return self._chol

    @property
    def log_det(self) -> float:
        return self._log_det

    def __repr__(self) -> str:
        return f"Gaussian(dim={self.dim}, mean={np.array2string(self.mean, precision=4)})"

    # ------------------------------------------------------------------ sampling and densities
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` samples, shape ``(n, D)``."""
        noise = rng.standard_normal((int(n), self.dim))
        return self.mean + noise @ self._chol.T

    def mahalanobis_sq(self, X: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances of the rows of ``X`` (shape ``(n, D)``) to the mean."""
        centred = np.atleast_2d(X) - self.mean
        white = solve_lower(self._chol, centred.T)
        return (white * white).sum(axis=0)

    def logpdf(self, X: np.ndarray) -> np.ndarray | float:
        """Log-density at the rows of ``X``; a float for a single vector of shape ``(D,)``."""
        X = np.asarray(X, dtype=np.float64)
        values = -0.5 * (self.mahalanobis_sq(X) + self.dim * _LOG_2PI + self._log_det)
        return float(values[0]) if X.ndim == 1 else values

    def entropy(self) -> float:
        """Differential entropy in nats."""
        return 0.5 * (self.dim * (1.0 + _LOG_2PI) + self._log_det)

    def kl(self, other: Gaussian) -> float:
        """KL(self ‖ other), in closed form."""
        if other.dim != self.dim:
            raise ValueError(f"other has dimension {other.dim}, expected {self.dim}")
        whitened_chol = solve_lower(other._chol, self._chol)
        trace_term = float((whitened_chol * whitened_chol).sum())
        whitened_mean = solve_lower(other._chol, self.mean - other.mean)
        mahalanobis = float(whitened_mean @ whitened_mean)
        value = 0.5 * (trace_term + mahalanobis - self.dim + other._log_det - self._log_det)
        return max(value, 0.0)

    # ------------------------------------------------------------------ construction
    @classmethod
    def fit(
        cls, X: np.ndarray, weights: np.ndarray | None = None, *, min_eig: float | None = None
    ) -> Gaussian:
        """Weighted maximum-likelihood Gaussian of the rows of ``X``; always positive definite.

        ``weights`` are normalised here (None: uniform). The covariance's eigenvalues are floored at
        ``min_eig`` (default: ``DEFAULT_EIG_FLOOR`` times the largest one), so a degenerate weighting
        (fewer effective samples than dimensions) still yields a usable policy.
        """
        X = as_matrix(X, "X")
        return cls._fit_arrays(X, check_weights(weights, X.shape[0]), min_eig)

    @classmethod
    def _fit_arrays(cls, X: np.ndarray, weights: np.ndarray, min_eig: float | None = None) -> Gaussian:
        """:meth:`fit` for a finite float64 ``X`` and normalised ``weights`` the core computed itself."""
        mean = weights @ X
        centred = X - mean
        cov = (centred * weights[:, None]).T @ centred
        return cls._from_arrays(mean, floor_eigenvalues(cov, min_eig))

    def interpolate(self, other: Gaussian, fraction: float) -> Gaussian:
        """The Gaussian a ``fraction`` of the way from self to other (means and covariances linearly).

        A convex combination of PD matrices is PD, and KL(result ‖ self) → 0 as fraction → 0, which is
        what makes this the always-available last resort of the KL guard.
        """
        mean = self.mean + fraction * (other.mean - self.mean)
        cov = self.cov + fraction * (other.cov - self.cov)
        return Gaussian._from_arrays(mean, cov)


def floor_eigenvalues(cov: np.ndarray, min_eig: float | None = None) -> np.ndarray:
    """Symmetrise ``cov`` and raise its eigenvalues to at least ``min_eig`` (relative floor if None).

    The eigendecomposition is only computed when needed: if ``cov − floor·I`` has a Cholesky factor,
    every eigenvalue already exceeds the floor (the relative floor is tested against the trace, an
    upper bound of the largest eigenvalue, so the shortcut never skips a floor the rule would apply).
    """
    cov = 0.5 * (cov + cov.T)
    size = cov.shape[0]
    test_floor = DEFAULT_EIG_FLOOR * float(np.trace(cov)) if min_eig is None else min_eig
    if test_floor > 0.0 and cholesky_lower(cov - test_floor * np.eye(size)) is not None:
        return cov
    eigvals, eigvecs = np.linalg.eigh(cov)
    top = float(eigvals[-1])
    if min_eig is None:
        if not top > 0.0:
            raise ValueError("cannot fit a covariance: all samples coincide (give min_eig to floor it)")
        min_eig = DEFAULT_EIG_FLOOR * top
    if eigvals[0] >= min_eig:
        return cov
    eigvals = np.maximum(eigvals, min_eig)
    floored = (eigvecs * eigvals) @ eigvecs.T
    return 0.5 * (floored + floored.T)
