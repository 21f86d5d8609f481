"""Full-covariance Gaussian policies: sampling, densities, closed-form KL and weighted ML fits.

Every quantity REPS and DREPS need from a policy (log-densities of samples, KL between two policies,
the WMLE update) lives here, computed from one cached Cholesky factor so that no caller ever inverts
a covariance itself.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from dreps_gym.numerics import all_finite, cholesky_lower, solve_lower, symmetric_eigh
from dreps_gym.validation import as_matrix, as_vector, check_count, check_fraction, check_weights

_LOG_2PI = float(np.log(2.0 * np.pi))
#: Eigenvalue floor of a fitted covariance, relative to its largest eigenvalue: fitted covariances
#: have a condition number ≤ 1/DEFAULT_EIG_FLOOR, whatever the scale of the samples.
DEFAULT_EIG_FLOOR = 1e-10
#: A fitted covariance keeps every standard deviation ≥ this many float spacings of its mean (times
#: √D): then rounding the mean to float64 moves it by at most 1/RESOLUTION_FACTOR standard deviations,
#: which costs KL ≤ ½·RESOLUTION_FACTOR⁻² = 5e-9 — so a converged policy can still satisfy a KL bound.
RESOLUTION_FACTOR = 1e4
_G = TypeVar("_G", bound="Gaussian")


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
    def _from_arrays(cls: type[_G], mean: np.ndarray, cov: np.ndarray, chol: np.ndarray | None = None) -> _G:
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
        noise = rng.standard_normal((check_count(n, "n"), self.dim))
        return self.mean + noise @ self._chol.T

    def mahalanobis_sq(self, X: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances of the rows of ``X`` (shape ``(n, D)``) to the mean."""
        X = np.atleast_2d(X)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (n, {self.dim}) or ({self.dim},), got {np.shape(X)}")
        centred = X - self.mean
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
        the larger of ``min_eig`` (absolute, default 0) and ``DEFAULT_EIG_FLOOR`` times the largest one,
        so a degenerate weighting (fewer effective samples than dimensions) still yields a usable
        policy, and so does an outlier row whatever its scale. Samples whose covariance overflows
        float64 raise ``ValueError`` naming ``X``.
        """
        X = as_matrix(X, "X")
        return cls._fit_arrays(X, check_weights(weights, X.shape[0]), min_eig)

    @classmethod
    def _fit_arrays(
        cls, X: np.ndarray, weights: np.ndarray, min_eig: float | None = None, name: str = "X"
    ) -> Gaussian:
        """:meth:`fit` for a finite float64 ``X`` and normalised ``weights`` the core computed itself."""
        mean = weights @ X
        centred = X - mean
        return cls._from_moments(mean, (centred * weights[:, None]).T @ centred, min_eig, name)

    @classmethod
    def _from_moments(
        cls, mean: np.ndarray, cov: np.ndarray, min_eig: float | None = None, name: str = "X"
    ) -> Gaussian:
        """A PD Gaussian from a fitted finite ``mean`` and covariance: overflow refused naming ``name``,
        eigenvalues floored at ``min_eig``, the relative floor and :func:`resolution_floor`."""
        if not all_finite(cov):  # the mean, a convex combination of finite rows, is finite
            raise ValueError(f"{name}: the weighted covariance of these samples overflows float64")
        floor = max(0.0 if min_eig is None else min_eig, resolution_floor(mean))
        return cls._from_arrays(mean, floor_eigenvalues(cov, floor))

    def interpolate(self, other: Gaussian, fraction: float) -> Gaussian:
        """The Gaussian a ``fraction`` of the way from self to other (means and covariances linearly).

        A convex combination of PD matrices is PD, and KL(result ‖ self) → 0 as fraction → 0, which is
        what makes this the always-available last resort of the KL guard. ``fraction`` must lie in
        [0, 1] (outside it the covariance may stop being positive definite).
        """
        fraction = check_fraction(fraction, "fraction")
        if other.dim != self.dim:
            raise ValueError(f"other has dimension {other.dim}, expected {self.dim}")
        mean = self.mean + fraction * (other.mean - self.mean)
        cov = self.cov + fraction * (other.cov - self.cov)
        return Gaussian._from_arrays(mean, cov)


def resolution_floor(mean: np.ndarray) -> float:
    """The smallest variance a policy with this ``mean`` may have: ``D·(RESOLUTION_FACTOR·ulp)²``.

    ``ulp`` is the float64 spacing at the mean's largest coordinate. Below it the policy's samples
    are mostly rounding and every representable move of the mean (at least one ulp) costs more KL than
    any bound allows, so a long run would be forced to break its bound or freeze; see
    :data:`RESOLUTION_FACTOR`.
    """
    spacing = float(np.spacing(np.abs(mean).max()))
    return mean.size * (RESOLUTION_FACTOR * spacing) ** 2


def within_reach(policy: Gaussian, thetas: np.ndarray) -> np.ndarray:
    """``policy.logpdf(thetas)``, refusing rows too far from the policy for float64.

    A row whose squared Mahalanobis distance overflows has log-density −inf: no weight, dual or fit
    can be computed from it, so it is refused with a ``ValueError`` naming ``thetas``.
    """
    log_density = np.asarray(policy.logpdf(thetas))
    if not all_finite(log_density):
        rows = np.flatnonzero(~np.isfinite(log_density))
        raise ValueError(
            f"thetas: row(s) {rows[:5].tolist()} lie too far from the policy for float64 "
            "(their log-density under it is -inf)"
        )
    return log_density


def floor_eigenvalues(cov: np.ndarray, min_eig: float | None = None) -> np.ndarray:
    """Symmetrise a finite ``cov`` and raise its eigenvalues to at least ``max(min_eig, r·λ_max)``.

    ``r = DEFAULT_EIG_FLOOR``. The relative part makes the floor scale-aware: an absolute floor alone
    is lost in the rounding of a covariance whose largest eigenvalue is 1e30 (an outlier row), and the
    result would not be positive definite in floating point. ``min_eig=None`` means no absolute part.

    The eigendecomposition is only computed when needed: if ``cov − floor·I`` has a Cholesky factor,
    every eigenvalue already exceeds the floor (the relative floor is tested against the trace, an
    upper bound of the largest eigenvalue, so the shortcut never skips a floor the rule would apply).
    """
    cov = 0.5 * (cov + cov.T)
    size = cov.shape[0]
    absolute = 0.0 if min_eig is None else float(min_eig)
    test_floor = max(absolute, DEFAULT_EIG_FLOOR * float(np.trace(cov)))
    if test_floor > 0.0 and cholesky_lower(cov - test_floor * np.eye(size)) is not None:
        return cov
    eigvals, eigvecs = symmetric_eigh(cov, "cov")
    floor = max(absolute, DEFAULT_EIG_FLOOR * float(eigvals[-1]))
    if not floor > 0.0:
        raise ValueError("cannot fit a covariance: all samples coincide (give min_eig to floor it)")
    if eigvals[0] >= floor:
        return cov
    eigvals = np.maximum(eigvals, floor)
    floored = (eigvecs * eigvals) @ eigvecs.T
    return 0.5 * (floored + floored.T)
