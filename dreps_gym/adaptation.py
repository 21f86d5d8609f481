"""How the weighted samples become the next policy: the paper's WMLE and the improved fit (issue 12).

REPS and DREPS solve for sample weights d_k and then project the weighted samples onto a Gaussian. The
paper projects by weighted maximum likelihood (WMLE): the mean ``μ' = Σ d_k θ_k`` and the weighted
covariance of the samples about μ'. A covariance has D(D+1)/2 entries, and the WMLE estimates all of
them afresh from the n_eff ≈ 10–20 effective samples of a batch of N = 50. In D ≥ 5 that estimate is
mostly sampling noise: its KL from the old policy alone exceeds ε, so the KL guard ends on
``interpolate`` in 70–100 % of updates (which gives the mean only 30 % of the bound), and being biased
small it collapses the distribution away from every optimum (17–20 of 20 REPS/DREPS runs on a 10-D
sphere, 12–20 of 20 on eq. 12 in 10-D and 20-D).

:class:`FitRule` gathers the alternatives measured for issue 12, each a change of the projection only
(the weights, the dual and the KL guard are untouched, so KL(new ‖ old) ≤ ε(1 + tol) still holds after
every update, and DREPS without clusters is still REPS with the same rule):

- ``rate="ess"`` (the improved default): the covariance moves only part of the way to the fit,
  ``Σ' = c Σ_fit + (1 − c) Σ``, at the learning rate of CMA-ES's rank-μ update,
  ``c = min(1, 2(n_eff − 2 + 1/n_eff)/((D + 2)² + n_eff))`` with n_eff = 1/Σd_k² the weights'
  effective sample size: the covariance changes by as much as the samples can support, the old one is
  the prior for the rest. In 2-D with n_eff ≳ 15 the rate is ≈ 1 and the update is the paper's; in 10-D
  it is ≈ 0.2, the guard passes on its first rung again and no run collapses.
- ``centre="old"`` (measured, not a default): the covariance is the weighted second moment about the
  **old** mean, ``Σ_WMLE + (μ' − μ)(μ' − μ)ᵀ``, which keeps the spread along the step the mean took (as
  CMA-ES's rank-μ estimate does). Alone it prevents the collapse too but leaves the guard interpolating
  in D ≥ 10; on top of the rate it speeds eq. 12 in 2-D to 1 % but loses Rastrigin basins (12 → 8 of 20).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dreps_gym.gaussian import Gaussian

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

        The covariance's eigenvalues are floored at 1e-12 × the old policy's mean variance (and at the
        relative and float-resolution floors of :meth:`Gaussian._from_moments`), so even degenerate
        weights (one sample carrying all the mass) give a positive definite policy.
        """
        floor = 1e-12 * float(np.trace(policy.cov)) / policy.dim
        if self == PAPER_FIT:  # the paper's WMLE
            return Gaussian._fit_arrays(thetas, weights, min_eig=floor, name="thetas")
        mean = weights @ thetas
        centred = thetas - (policy.mean if self.centre == "old" else mean)
        cov = (centred * weights[:, None]).T @ centred
        if self.rate == "ess":
            rate = covariance_rate(1.0 / float(weights @ weights), policy.dim)
            cov = rate * cov + (1.0 - rate) * policy.cov
        return Gaussian._from_moments(mean, cov, floor, name="thetas")


#: The paper's projection: WMLE about the new mean.
PAPER_FIT = FitRule()
