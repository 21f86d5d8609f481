"""Gaussian policies: sampling, densities, closed-form KL and weighted ML fits.

Every quantity REPS and DREPS need from a policy (log-densities of samples, KL between two policies,
the WMLE update) lives here, computed from one cached Cholesky factor so that no caller ever inverts
a covariance itself.

A policy is either **full** (any positive definite covariance) or **diagonal** (:meth:`Gaussian.diagonal`:
only the D variances are stored). A diagonal policy costs O(D) memory and O(N·D) per density, sample
or KL, where a full one costs O(D²) memory and O(D³) per factorisation: at D = 300 that is the
difference between microseconds and tens of milliseconds per update. Its dense ``cov`` and ``chol`` are
built only when asked for (plotting, saving), never on the update path.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from dreps_gym.numerics import (
    all_finite,
    cholesky_lower,
    solve_lower,
    symmetric_eigenvalues,
    symmetric_eigh,
)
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

    __slots__ = ("_chol", "_cov", "_log_det", "_var", "mean")
    mean: np.ndarray
    _cov: np.ndarray | None
    _chol: np.ndarray | None
    _var: np.ndarray | None
    _log_det: float

    def __init__(self, mean: np.ndarray, cov: np.ndarray) -> None:
        mean_arr = as_vector(mean, "mean")
        cov_arr = as_matrix(cov, "cov", mean_arr.size)
        halved = 0.5 * cov_arr  # halves: the difference of entries near ±1.8e308 would overflow
        if np.abs(halved - halved.T).max() > 1e-8 * np.abs(halved).max():
            raise ValueError("cov must be symmetric")
        self._assign(mean_arr, cov_arr)

    @classmethod
    def diagonal(cls: type[_G], mean: np.ndarray, variances: np.ndarray) -> _G:
        """N(mean, diag(variances)), stored as its D variances (every variance finite and > 0)."""
        mean_arr = as_vector(mean, "mean")
        var_arr = as_vector(variances, "variances", mean_arr.size)
        if not var_arr.min() > 0.0:
            raise ValueError("variances must all be > 0")
        return cls._from_variances(mean_arr, var_arr)

    @classmethod
    def _from_variances(cls: type[_G], mean: np.ndarray, variances: np.ndarray) -> _G:
        """A diagonal Gaussian from float64 arrays the core computed itself (variances > 0, finite)."""
        instance = cls.__new__(cls)
        for arr in (mean, variances):
            arr.setflags(write=False)
        instance.mean, instance._var = mean, variances
        instance._cov = instance._chol = None
        instance._log_det = float(np.log(variances).sum())
        return instance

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
            cov = _symmetrised(cov)
            chol = cholesky_lower(cov)
            if chol is None:
                raise ValueError("cov must be positive definite (its Cholesky factorisation failed)")
        for arr in (mean, cov, chol):
            arr.setflags(write=False)
        self.mean, self._cov, self._chol, self._var = mean, cov, chol, None
        self._log_det = 2.0 * float(np.log(chol.diagonal()).sum())

    # ------------------------------------------------------------------ basic properties
    @property
    def dim(self) -> int:
        return int(self.mean.size)

    @property
    def is_diagonal(self) -> bool:
        """True for a policy stored as its variances (:meth:`diagonal`)."""
        return self._var is not None

    @property
    def cov(self) -> np.ndarray:
        """The covariance matrix (built on first use for a diagonal policy: O(D²) memory)."""
        if self._cov is None:
            cov = np.diag(self.variances)  # a diagonal policy: _var is set
            cov.setflags(write=False)
            self._cov = cov
        return self._cov

    @property
    def chol(self) -> np.ndarray:
        """Lower Cholesky factor L with cov = L Lᵀ (built on first use for a diagonal policy)."""
        if self._chol is None:
            chol = np.diag(np.sqrt(self.variances))
            chol.setflags(write=False)
            self._chol = chol
        return self._chol

    @property
    def variances(self) -> np.ndarray:
        """The diagonal of the covariance (O(D) for a diagonal policy)."""
        return self._var if self._var is not None else self.cov.diagonal()

    @property
    def largest_std(self) -> float:
        """The square root of the covariance's largest eigenvalue (O(D) for a diagonal policy)."""
        if self._var is not None:
            return float(np.sqrt(self._var.max()))
        return float(np.sqrt(max(float(symmetric_eigenvalues(self.cov, "cov")[-1]), 0.0)))

    def whiten(self, values: np.ndarray) -> np.ndarray:
        """``L⁻¹ values`` for a vector ``(D,)`` or the columns of a ``(D, n)`` array."""
        if self._var is not None:
            scale = np.sqrt(self._var)
            return values / (scale if values.ndim == 1 else scale[:, None])
        return solve_lower(self.chol, values)

    def trace_ratio(self, other: Gaussian) -> float:
        """``tr(Σ_other⁻¹ Σ_self)``: the covariance part of KL(self ‖ other) before the log-determinants."""
        if self._var is not None and other._var is not None:
            return float((self._var / other._var).sum())
        whitened_chol = solve_lower(other.chol, self.chol)
        return float((whitened_chol * whitened_chol).sum())

    @property
    def log_det(self) -> float:
        return self._log_det

    def __repr__(self) -> str:
        return f"Gaussian(dim={self.dim}, mean={np.array2string(self.mean, precision=4)})"

    # ------------------------------------------------------------------ sampling and densities
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` samples, shape ``(n, D)``."""
        noise = rng.standard_normal((check_count(n, "n"), self.dim))
        if self._var is not None:
            return self.mean + noise * np.sqrt(self._var)
        return self.mean + noise @ self.chol.T

    def mahalanobis_sq(self, X: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances of the rows of ``X`` (shape ``(n, D)``) to the mean."""
        X = np.atleast_2d(X)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (n, {self.dim}) or ({self.dim},), got {np.shape(X)}")
        centred = X - self.mean
        if self._var is not None:  # a matrix-vector product: one pass, no (n, D) temporary but centred
            with np.errstate(over="ignore"):  # inf: too far for float64 (see within_reach)
                return np.square(centred, out=centred) @ (1.0 / self._var)
        white = solve_lower(self.chol, centred.T)
        with np.errstate(over="ignore"):  # inf: a row too far for float64, which within_reach refuses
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
        trace_term = self.trace_ratio(other)
        whitened_mean = other.whiten(self.mean - other.mean)
        with np.errstate(over="ignore"):  # inf: the means are farther apart than float64 measures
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
        return blend(self, other, fraction, fraction)

    def moved(self, mean: np.ndarray) -> Gaussian:
        """The same covariance (and storage) about another finite ``mean``."""
        mean_arr = as_vector(mean, "mean", self.dim)
        if self._var is not None:
            return Gaussian._from_variances(mean_arr, self._var)
        return Gaussian._from_arrays(mean_arr, self.cov, self.chol)

    def scaled(self, factor: float) -> Gaussian:
        """N(mean, factor · cov) for a ``factor`` > 0, keeping the storage (diagonal or full)."""
        if self._var is not None:
            return Gaussian._from_variances(self.mean, factor * self._var)
        return Gaussian._from_moments(self.mean, factor * self.cov, 0.0, name="the scaled covariance")


def blend(old: Gaussian, new: Gaussian, mean_step: float, cov_step: float) -> Gaussian:
    """``N(μ + t_μ(μ' − μ), Σ + t_Σ(Σ' − Σ))`` for steps in [0, 1]: PD as a convex combination; diagonal
    when both policies are."""
    mean = old.mean + mean_step * (new.mean - old.mean)
    if old.is_diagonal and new.is_diagonal:
        return Gaussian._from_variances(mean, old.variances + cov_step * (new.variances - old.variances))
    return Gaussian._from_arrays(mean, old.cov + cov_step * (new.cov - old.cov))


def diagonal_from_moments(
    mean: np.ndarray, variances: np.ndarray, min_eig: float | None = None, name: str = "X"
) -> Gaussian:
    """The diagonal counterpart of :meth:`Gaussian._from_moments`: overflow refused naming ``name``,
    variances floored at ``min_eig``, ``DEFAULT_EIG_FLOOR`` × the largest and :func:`resolution_floor`."""
    if not all_finite(variances):
        raise ValueError(f"{name}: the weighted variances of these samples overflow float64")
    floor = max(0.0 if min_eig is None else min_eig, resolution_floor(mean))
    floor = max(floor, DEFAULT_EIG_FLOOR * float(variances.max()))
    if not floor > 0.0:
        raise ValueError("cannot fit a covariance: all samples coincide (give min_eig to floor it)")
    return Gaussian._from_variances(mean, np.maximum(variances, floor))


_HALF_MAX = 0.5 * float(np.finfo(np.float64).max)


def _symmetrised(cov: np.ndarray) -> np.ndarray:
    """``(cov + covᵀ)/2``; from halves when an entry is past half of float64's largest (the sum would
    overflow), which rounds differently only for subnormal entries."""
    if float(np.abs(cov).max()) > _HALF_MAX:
        return 0.5 * cov + 0.5 * cov.T
    return 0.5 * (cov + cov.T)


def resolution_floor(mean: np.ndarray) -> float:
    """The smallest variance a policy with this ``mean`` may have: ``D·(RESOLUTION_FACTOR·ulp)²``.

    ``ulp`` is the float64 spacing at the mean's largest coordinate. Below it the policy's samples
    are mostly rounding and every representable move of the mean (at least one ulp) costs more KL than
    any bound allows, so a long run would be forced to break its bound or freeze; see
    :data:`RESOLUTION_FACTOR`.
    """
    spacing = float(np.spacing(np.abs(mean).max()))
    return mean.size * (RESOLUTION_FACTOR * spacing) ** 2


def within_reach(policy: Gaussian, thetas: np.ndarray, log_density: np.ndarray | None = None) -> np.ndarray:
    """``policy.logpdf(thetas)``, refusing rows too far from the policy for float64.

    A row whose squared Mahalanobis distance overflows has log-density −inf: no weight, dual or fit
    can be computed from it, so it is refused with a ``ValueError`` naming ``thetas``. A caller that
    already has the log-densities passes them as ``log_density`` (they are checked the same way).
    """
    density = np.asarray(policy.logpdf(thetas) if log_density is None else log_density)
    if not all_finite(density):
        rows = np.flatnonzero(~np.isfinite(density))
        raise ValueError(
            f"thetas: row(s) {rows[:5].tolist()} lie too far from the policy for float64 "
            "(their log-density under it is -inf)"
        )
    return density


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
