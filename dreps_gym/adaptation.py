"""How the weighted samples become the next policy: the paper's WMLE and the improved fit (docs/algorithm.md).

REPS and DREPS solve for sample weights d_k and then project the weighted samples onto a Gaussian. The
paper projects by weighted maximum likelihood (WMLE): the mean ``μ' = Σ d_k θ_k`` and the weighted
covariance of the samples about μ'. A covariance has D(D+1)/2 entries, and the WMLE estimates all of
them afresh from the n_eff ≈ 10–20 effective samples of a batch of N = 50. In D ≥ 5 that estimate is
mostly sampling noise: its KL from the old policy alone exceeds ε, so the KL guard ends on
``interpolate`` in 70–100 % of updates (which gives the mean only 30 % of the bound), and being biased
small it collapses the distribution away from every optimum (17–20 of 20 REPS/DREPS runs on a 10-D
sphere, 12–20 of 20 on eq. 12 in 10-D and 20-D).

:class:`FitRule` gathers the alternatives measured for the improved fit, each a change of the projection only
(the weights, the dual and the KL guard are untouched, so KL(new ‖ old) ≤ ε(1 + tol) still holds after
every update, and DREPS without clusters is still REPS with the same rule):

- ``rate="ess"`` (the improved default): the covariance moves only part of the way to the fit,
  ``Σ' = c Σ_fit + (1 − c) Σ``, at the learning rate of CMA-ES's rank-μ update,
  ``c_μ = min(1, 2(n_eff − 2 + 1/n_eff)/((D + 2)² + n_eff))`` with n_eff = 1/Σd_k² the weights'
  effective sample size: the covariance changes by as much as the samples can support, the old one is
  the prior for the rest. In 2-D with n_eff ≳ 15 the rate is ≈ 1 and the update is the paper's; in
  10-D it is ≈ 0.1–0.2, the guard passes on its first rung again and no run collapses. Its cost: at
  D = 84 (the circle task) it is ≈ 0.003, too slow to adapt within a budget of tens of updates; a floor
  of 0.1 fixed that task but lost half the multimodal successes of BBOB at D = 20 (docs/algorithm.md).
- ``centre="old"`` (measured, not a default): the covariance is the weighted second moment about the
  **old** mean, ``Σ_WMLE + (μ' − μ)(μ' − μ)ᵀ``, which keeps the spread along the step the mean took (as
  CMA-ES's rank-μ estimate does). Alone it prevents the collapse too but leaves the guard interpolating
  in D ≥ 10; on top of the rate it speeds eq. 12 in 2-D to 1 % but loses Rastrigin basins (12 → 8 of 20).

The improved variant also adapts the covariance's **scale** after the fit (:func:`advance_path`,
:func:`scale_within_bound`; the strategy keeps the path): CMA-ES's cumulative step-size adaptation on
the moves of plain REPS' weighted mean (DREPS' own weights include the clusters' steering, which is no
evidence of a slope), limited so that the scaled policy still satisfies the KL bound. A REPS fit
can only keep or shrink the spread it sampled with, so on a slope it crawls at a step of about one
standard deviation per update and near an optimum it narrows whether or not the mean has arrived; the
path widens the distribution while consecutive moves agree and narrows it when they cancel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dreps_gym.gaussian import Gaussian, diagonal_from_moments

Centre = Literal["new", "old"]
CENTRES: tuple[Centre, ...] = ("new", "old")
Rate = Literal["one", "ess"]
RATES: tuple[Rate, ...] = ("one", "ess")


def covariance_rate(n_eff: float, dim: int) -> float:
    """CMA-ES's rank-μ learning rate ``min(1, 2(n_eff − 2 + 1/n_eff)/((D + 2)² + n_eff))`` (≥ 0)."""
    return min(1.0, max(0.0, 2.0 * (n_eff - 2.0 + 1.0 / n_eff) / ((dim + 2.0) ** 2 + n_eff)))


def diagonal_rate(n_eff: float, dim: int) -> float:
    """sep-CMA-ES's rank-μ rate, diagonal covariance: ``min(1, (n_eff − 2 + 1/n_eff)/(D + 4√D + n_eff/2))``.

    A diagonal model has D entries instead of D(D+1)/2, so the same samples support a rate about
    (D + 2)/3 times the full model's (Ros & Hansen 2008; the form is pycma's ``cmu_sep``): at D = 84
    and n_eff ≈ 20 it is ≈ 0.14 where the full rate is 0.005.
    """
    return min(1.0, max(0.0, (n_eff - 2.0 + 1.0 / n_eff) / (dim + 4.0 * np.sqrt(dim) + 0.5 * n_eff)))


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
        if policy.is_diagonal:
            return self._fit_diagonal(thetas, weights, policy)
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

    def _fit_diagonal(self, thetas: np.ndarray, weights: np.ndarray, policy: Gaussian) -> Gaussian:
        """:meth:`fit` for a diagonal policy: the weighted variances per coordinate, O(N·D), at
        :func:`diagonal_rate` for ``rate="ess"``; the result is diagonal too."""
        old_variances = policy.variances
        floor = 1e-12 * float(old_variances.mean())
        mean = weights @ thetas
        centred = thetas - (policy.mean if self.centre == "old" else mean)
        variances = weights @ (centred * centred)
        if self.rate == "ess":
            rate = diagonal_rate(1.0 / float(weights @ weights), policy.dim)
            variances = rate * variances + (1.0 - rate) * old_variances
        return diagonal_from_moments(mean, variances, floor, name="thetas")


#: The paper's projection: WMLE about the new mean.
PAPER_FIT = FitRule()


# ---------------------------------------------------------------------------------------------- step size
def step_size_constants(n_eff: float, dim: int) -> tuple[float, float]:
    """CMA-ES's cumulation rate and damping of the step-size path for an effective sample size n_eff:
    ``c_σ = (n_eff + 2)/(D + n_eff + 5)``, ``d_σ = 1 + c_σ + 2 max(0, √((n_eff − 1)/(D + 1)) − 1)``."""
    rate = (n_eff + 2.0) / (dim + n_eff + 5.0)
    damping = 1.0 + rate + 2.0 * max(0.0, float(np.sqrt(max(n_eff - 1.0, 0.0) / (dim + 1.0))) - 1.0)
    return rate, damping


def expected_norm(dim: int) -> float:
    """E‖N(0, I_D)‖, by the usual series ``√D (1 − 1/(4D) + 1/(21D²))``."""
    return float(np.sqrt(dim) * (1.0 - 1.0 / (4.0 * dim) + 1.0 / (21.0 * dim * dim)))


def advance_path(
    path: np.ndarray, mean_step: np.ndarray, policy: Gaussian, n_eff: float
) -> tuple[np.ndarray, float]:
    """One step of cumulative step-size adaptation (CSA); returns ``(new path, log variance factor)``.

    ``mean_step`` is the move of the weighted mean, μ_fit − μ. Whitened by the old policy and scaled by
    √n_eff it is N(0, I) when the weights carry no information (random selection), so the path
    ``p ← (1 − c_σ) p + √(c_σ(2 − c_σ)) · √n_eff L⁻¹ Δμ`` has length ≈ E‖N(0, I)‖ then. Longer means
    consecutive steps agree (the distribution is too narrow for the slope it is on: widen it), shorter
    that they cancel (it straddles an optimum: narrow it). The covariance's log factor is
    ``2 (c_σ/d_σ)(‖p‖/E‖N(0, I)‖ − 1)`` (twice the log step size: it scales a variance).
    """
    rate, damping = step_size_constants(n_eff, policy.dim)
    white = policy.whiten(mean_step) * np.sqrt(n_eff)
    path = (1.0 - rate) * path + np.sqrt(rate * (2.0 - rate)) * white
    return path, 2.0 * (rate / damping) * (float(np.linalg.norm(path)) / expected_norm(policy.dim) - 1.0)


#: ``exp`` of more overflows float64 (e⁷⁰⁹ ≈ 8·10³⁰⁷).
_LOG_FACTOR_MAX = 709.0


def scale_within_bound(
    old: Gaussian, new: Gaussian, log_factor: float, bound: float, kl: float | None = None
) -> tuple[Gaussian, float, float]:
    """``N(μ', f Σ')`` with ``ln f`` taken toward 0 until KL(· ‖ old) ≤ bound; returns ``(policy, f, KL)``.

    ``new`` already satisfies the bound (the KL guard made sure), and the KL of the scaled policy,
    ``KL(1) + ½((f − 1) tr(Σ⁻¹Σ') − D ln f)``, is convex in ln f, so the allowed factors form an interval
    around 1 and halving ln f reaches it. The closed form picks the factor; :meth:`Gaussian.kl` checks it,
    and if rounding still breaks the bound the unscaled ``new`` is returned. ``kl`` is KL(new ‖ old) when
    the caller has it (the guard computed it), sparing a factorisation per update.
    """
    base = new.kl(old) if kl is None else kl
    trace = new.trace_ratio(old)
    for _ in range(60):
        if log_factor < _LOG_FACTOR_MAX:  # past it exp overflows: no bound admits such a factor
            factor = float(np.exp(log_factor))
            if base + 0.5 * ((factor - 1.0) * trace - old.dim * log_factor) <= bound:
                break
        log_factor *= 0.5
    else:
        return new, 1.0, base
    if log_factor == 0.0:
        return new, 1.0, base
    candidate = new.scaled(factor)
    kl = candidate.kl(old)
    return (candidate, factor, kl) if kl <= bound else (new, 1.0, base)
