"""How the weighted samples become the next policy: the paper's WMLE and the improved fit (issue 12).

REPS and DREPS solve for sample weights d_k and then project the weighted samples onto a Gaussian. The
paper projects by weighted maximum likelihood (WMLE): the mean ``μ' = Σ d_k θ_k`` and the covariance of
the samples **about μ'**. Measured on the eq. (12) family, the sphere and the ellipsoid in D ≥ 5 at
N = 50, that covariance shrinks faster than the mean can travel: the variance along the direction the
mean just moved is exactly what the fit removes, so the distribution collapses away from every optimum
(17–20 of 20 REPS/DREPS runs on a 10-D sphere) and the KL guard's ``interpolate`` rung ends 100 % of
updates.

:class:`FitRule` gathers the alternatives, each a change of the projection only (the weights, the dual
and the KL guard are untouched, so KL(new ‖ old) ≤ ε(1 + tol) still holds after every update):

- ``centre="old"``: the covariance is the weighted second moment about the **old** mean,
  ``Σ' = Σ d_k (θ_k − μ)(θ_k − μ)ᵀ = Σ_WMLE + (μ' − μ)(μ' − μ)ᵀ``. The extra rank-one term keeps the
  spread along the step the mean took (the same estimate CMA-ES's rank-μ update uses), so a policy that
  is still travelling keeps its reach and one that has arrived (μ' ≈ μ) shrinks as before.
- ``rate="ess"``: the fit only moves the covariance part of the way, ``Σ' = c Σ_fit + (1 − c) Σ`` with
  the learning rate ``c = min(1, 2(n_eff − 2 + 1/n_eff)/((D + 2)² + n_eff))`` of CMA-ES's rank-μ update
  (n_eff = 1/Σd_k², the weights' effective sample size). A covariance has D(D+1)/2 entries and
  n_eff samples estimate it: with n_eff ≪ D² the full fit is mostly sampling noise, its KL from the old
  policy alone exceeds ε and the guard interpolates every update (the mean then gets only 30 % of the
  bound). With the rate, the covariance change stays within what the samples support, the guard
  passes on its first rung again, and in 2-D with n_eff ≳ 15 the rate is ≈ 1 (the paper's fit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dreps_gym.gaussian import Gaussian, floor_eigenvalues

Centre = Literal["new", "old"]
CENTRES: tuple[Centre, ...] = ("new", "old")
Rate = Literal["one", "ess"]
RATES: tuple[Rate, ...] = ("one", "ess")


def covariance_rate(n_eff: float, dim: int) -> float:
    """CMA-ES's rank-μ learning rate ``min(1, 2(n_eff − 2 + 1/n_eff)/((D + 2)² + n_eff))`` (≥ 0)."""
    return min(1.0, max(0.0, 2.0 * (n_eff - 2.0 + 1.0 / n_eff) / ((dim + 2.0) ** 2 + n_eff)))


@dataclass(frozen=True)
class FitRule:
    """The projection of weighted samples onto the next Gaussian policy (see the module docstring)."""

    centre: Centre = "new"
    rate: Rate = "one"

    def __post_init__(self) -> None:
        if self.centre not in CENTRES:
            raise ValueError(f"centre must be one of {CENTRES}, got {self.centre!r}")
        if self.rate not in RATES:
            raise ValueError(f"rate must be one of {RATES}, got {self.rate!r}")

    def fit(self, thetas: np.ndarray, weights: np.ndarray, policy: Gaussian) -> Gaussian:
        """The next policy from samples ``thetas`` with normalised ``weights``, drawn near ``policy``.

        The covariance's eigenvalues are floored at 1e-12 × the old policy's mean variance, so even
        degenerate weights (one sample carrying all the mass) give a positive definite policy.
        """
        floor = 1e-12 * float(np.trace(policy.cov)) / policy.dim
        if self == PAPER_FIT:  # the paper's WMLE
            return Gaussian._fit_arrays(thetas, weights, min_eig=floor)
        mean = weights @ thetas
        centred = thetas - (policy.mean if self.centre == "old" else mean)
        cov = (centred * weights[:, None]).T @ centred
        if self.rate == "ess":
            rate = covariance_rate(1.0 / float(weights @ weights), policy.dim)
            cov = rate * cov + (1.0 - rate) * policy.cov
        return Gaussian._from_arrays(mean, floor_eigenvalues(cov, floor))


#: The paper's projection: WMLE about the new mean.
PAPER_FIT = FitRule()
