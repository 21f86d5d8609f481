"""DREPS (``docs/theory.md``): the corrected dual, its constrained solver, and the KL-guarded update.

One idea in one module: an update from the batch to the next policy. The dual, its solver and the guard
that accepts or backs off the solution share the same prepared batch and multipliers.

Multipliers are stacked as ``c = [η, ν_1..ν_L, ω_1..ω_H]`` (L low / repulsive, H high / attractive
clusters). With ``Λ = η + Σω − Σν`` and, per sample,
``A_k = η log q_k − Σ ν_i log g_ik + Σ ω_i log g_ik + r_k`` and ``s_k = A_k/Λ − log p_k``, the dual is

    h(c) = ηε − ξΣν + χΣω + Λ (log Σ_k exp(s_k) − log N),

the perspective of a log-sum-exp composed with an affine map, hence convex wherever Λ > 0 (it may be
unbounded below when the sampled constraints are infeasible; the multipliers are boxed for that case).
Its gradient is ``∂h/∂c_j = b_j + σ_j·L + Σ_k d_k (M_kj − σ_j A_k/Λ)``, with ``d = softmax(s)``,
``L = log Σ exp(s) − log N``, ``M = [log q, −log g_low, log g_high]``, ``σ = [1, −1…, +1…]`` and
``b = [ε, −ξ…, χ…]``.

Like REPS, the dual is solved for rewards normalised to [−1, 0] (h is homogeneous of degree one in
rewards and multipliers jointly), so ``nu_min`` is expressed in units of the batch's reward range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import minimize

from dreps_gym.active_set import EVALUATION_LIMIT, NON_FINITE, STOPPED, minimize_active_set
from dreps_gym.adaptation import PAPER_FIT, FitRule
from dreps_gym.gaussian import Gaussian, blend, within_reach
from dreps_gym.limits import MAX_HALVINGS, MAX_KL
from dreps_gym.numerics import softmax, solve_lower, symmetric_eigenvalues
from dreps_gym.reps import normalise_rewards, solve_normalised_eta, weights_at_eta
from dreps_gym.validation import (
    check_count,
    check_log_ratio,
    check_non_negative,
    check_positive,
    check_samples,
    check_within,
)

NuSplit = Literal["paper", "equal"]
#: Smallest admissible Λ = η + ω − ν, in normalised reward units.
LAMBDA_MIN = 1e-6
#: Box on the normalised multipliers: where the sampled constraints are infeasible the dual is unbounded.
MULTIPLIER_MAX = 1e4
#: A solution with a multiplier at this fraction of its box or beyond is reported infeasible.
_BOXED = 0.99
ETA_MIN = 1e-9
#: π's Gaussian part must keep at least this fraction κ of q's precision in every direction
#: (λ_min of the whitened precision ≥ κ), i.e. repulsion may widen π by at most 1/κ per update.
#: Without it a narrow repulsive cluster makes π ∝ q^{η/Λ} g^{−ν/Λ}…
#: unnormalisable, its sample estimate is ruled by the farthest samples, and the policy drifts away.
CURVATURE_MARGIN = 0.9
#: Default KL-guard tolerance: an update passes when KL(new ‖ old) ≤ ε · (1 + KL_TOLERANCE).
KL_TOLERANCE = 0.1
MAX_BACKTRACKS = 4
_INTERPOLATION_STEPS = 100
#: The covariance step aims this far (relatively) under its KL budget, so Newton stops on the safe side.
_INTERPOLATION_MARGIN = 1e-9
#: Largest share of the KL bound the mean may take when the guard interpolates (the covariance gets the rest).
MEAN_SHARE = 0.3


@dataclass(frozen=True)
class _Dual:
    """The DREPS dual for fixed samples, as ``h(c)`` and its gradient (see the module docstring)."""

    features: np.ndarray  # M, (N, 1 + L + H)
    signs: np.ndarray  # σ
    linear: np.ndarray  # b
    rewards: np.ndarray
    log_sampling: np.ndarray
    curvature_row: np.ndarray  # k with k·c ≥ 0 ⇒ π normalisable (see curvature_row())

    def __call__(self, multipliers: np.ndarray) -> tuple[float, np.ndarray]:
        value, gradient, _ = self.evaluate(multipliers, with_hessian=False)
        return value, gradient

    def evaluate(
        self, multipliers: np.ndarray, with_hessian: bool = True
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """``h``, ``∇h`` and ``∇²h = J_cᵀ diag(d) J_c / Λ``, with ``J = M − (A/Λ) σᵀ`` (so ``∇h = b +
        σL + dᵀJ``) and ``J_c`` its d-weighted centring: PSD, and cheap once ``d`` and ``J`` are known.
        Outside the domain (Λ ≤ 0) the value is ``inf`` and the derivatives NaN."""
        size = multipliers.size
        temperature = float(self.signs @ multipliers)
        if not temperature > 0.0:
            return np.inf, np.full(size, np.nan), np.full((size, size), np.nan)
        # In place where an array is not needed again: the solver calls this ~10 times per solve on a few
        # hundred samples, where each temporary costs about as much as the arithmetic.
        scaled = self.features @ multipliers
        scaled += self.rewards
        scaled /= temperature
        weights = scaled - self.log_sampling  # the exponents s, shifted and exponentiated in place
        top = float(weights.max())
        weights -= top
        np.exp(weights, out=weights)
        total = float(weights.sum())
        weights /= total
        log_mean = top + math.log(total) - math.log(scaled.size)
        value = float(self.linear @ multipliers) + temperature * log_mean
        jacobian = self.features - scaled[:, None] * self.signs
        mean_jacobian = weights @ jacobian
        gradient = self.linear + self.signs * log_mean + mean_jacobian
        if not with_hessian:
            return value, gradient, np.empty((0, 0))
        jacobian -= mean_jacobian  # centred
        return value, gradient, (jacobian * weights[:, None]).T @ jacobian / temperature

    def hessian(self, multipliers: np.ndarray) -> np.ndarray:
        return self.evaluate(multipliers)[2]

    def weights(self, multipliers: np.ndarray) -> np.ndarray:
        temperature = float(self.signs @ multipliers)
        return softmax((self.features @ multipliers + self.rewards) / temperature - self.log_sampling)


def _build_dual(
    rewards: np.ndarray,
    log_q: np.ndarray,
    log_p: np.ndarray,
    log_low: np.ndarray,
    log_high: np.ndarray,
    epsilon: float,
    xi: float | np.ndarray,
    chi: float | np.ndarray,
    curvature: np.ndarray | None = None,
) -> _Dual:
    """The dual for these samples; ``xi``/``chi`` are one bound for every cluster or one per cluster."""
    n_low, n_high = log_low.shape[1], log_high.shape[1]
    if curvature is None:
        curvature = np.concatenate([[1.0 - CURVATURE_MARGIN], np.zeros(n_low + n_high)])
    return _Dual(
        features=np.column_stack([log_q, -log_low, log_high]),
        signs=np.concatenate([[1.0], -np.ones(n_low), np.ones(n_high)]),
        linear=np.concatenate([[epsilon], -xi * np.ones(n_low), chi * np.ones(n_high)]),
        rewards=rewards,
        log_sampling=log_p,
        curvature_row=curvature,
    )


def whitened_precisions(policy: Gaussian, clusters: Sequence[Gaussian]) -> np.ndarray:
    """``A_i = Lᵀ Σ_i⁻¹ L`` per cluster (L the policy's Cholesky factor): its precision in q's frame."""
    stacked = [_whitened_precision(policy, cluster) for cluster in clusters]
    return np.stack(stacked) if stacked else np.zeros((0, policy.dim, policy.dim))


def _whitened_precision(policy: Gaussian, cluster: Gaussian) -> np.ndarray:
    half = solve_lower(cluster.chol, policy.chol)
    return half.T @ half


def _precision_extremes(policy: Gaussian, cluster: Gaussian) -> np.ndarray:
    """The smallest and largest eigenvalue of the cluster's whitened precision ``A = Lᵀ Σ_i⁻¹ L``.

    1 and 1 when the cluster shares the policy's covariance (a repulsor at ``low_shrinkage=1``); for
    two diagonal Gaussians A is the diagonal of variance ratios, O(D).
    """
    if policy.is_diagonal:
        shared = cluster.is_diagonal and cluster.variances is policy.variances
    else:
        shared = cluster.chol is policy.chol
    if shared:
        return np.ones(2)
    if policy.is_diagonal and cluster.is_diagonal:
        ratios = policy.variances / cluster.variances
        return np.array([ratios.min(), ratios.max()])
    return symmetric_eigenvalues(_whitened_precision(policy, cluster))[[0, -1]]


def curvature_row(policy: Gaussian, low: Sequence[Gaussian], high: Sequence[Gaussian]) -> np.ndarray:
    """Row k of the linear constraint ``k·c ≥ 0`` that keeps π normalisable with margin κ.

    π's Gaussian part has whitened precision ``M̃(c)/Λ`` with ``M̃ = ηI − Σ ν_i A_i + Σ ω_i A_i``. The
    requirement ``λ_min(M̃) ≥ κΛ`` is implied (Weyl's inequality) by
    ``η(1 − κ) − Σ ν_i (λ_max(A_i) − κ) + Σ ω_i (λ_min(A_i) − κ) ≥ 0``: linear, so the dual keeps
    linear constraints only, at the price of being conservative when several clusters point different ways.
    """
    return np.concatenate([[1.0 - CURVATURE_MARGIN], *_curvature_entries(policy, low, high)])


def _curvature_entries(
    policy: Gaussian, low: Sequence[Gaussian], high: Sequence[Gaussian]
) -> tuple[np.ndarray, np.ndarray]:
    """The ν and ω entries of :func:`curvature_row`; a cluster sharing the policy's factor has A_i = I."""

    sharpest = np.array([_precision_extremes(policy, g)[1] for g in low])
    flattest = np.array([_precision_extremes(policy, g)[0] for g in high])
    return -(sharpest - CURVATURE_MARGIN), flattest - CURVATURE_MARGIN


def dreps_dual(
    multipliers: np.ndarray,
    rewards: np.ndarray,
    log_q: np.ndarray,
    log_p: np.ndarray,
    log_low: np.ndarray,
    log_high: np.ndarray,
    epsilon: float,
    xi: float,
    chi: float,
) -> tuple[float, np.ndarray]:
    """The DREPS dual h and its gradient at ``multipliers = [η, ν_1..ν_L, ω_1..ω_H]`` (reward units).

    ``log_low``/``log_high`` are ``(N, L)``/``(N, H)`` arrays of ``log g_i(θ_k)``; ``log_q``/``log_p`` the
    log-densities of the samples under the current policy and the sampling distribution.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    n = rewards.size
    dual = _build_dual(
        rewards,
        np.asarray(log_q, dtype=np.float64),
        np.asarray(log_p, dtype=np.float64),
        np.asarray(log_low, dtype=np.float64).reshape(n, -1),
        np.asarray(log_high, dtype=np.float64).reshape(n, -1),
        epsilon,
        xi,
        chi,
    )
    return dual(np.asarray(multipliers, dtype=np.float64))


def split_nu_min(nu_min: float | Sequence[float], low: Sequence[Gaussian], rule: NuSplit) -> np.ndarray:
    """Per-cluster minimum repulsion ν_min,i summing to ``nu_min``.

    ``rule="paper"``: ν_min,i ∝ 1/sqrt(|R̄_i|) (the paper's appendix, R̄_i the cluster's mean reward),
    falling back to an equal split when a cluster's mean reward is unknown or zero; ``"equal"``: equal.
    An array gives the per-cluster values directly.
    """
    n_low = len(low)
    if np.ndim(nu_min) == 1:
        message = f"nu_min must be a number or {n_low} non-negative numbers, got {nu_min!r}"
        try:
            values = np.asarray(nu_min, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(message) from None
        if values.shape != (n_low,) or np.any(values < 0) or not np.all(np.isfinite(values)):
            raise ValueError(message)
        return values
    total = check_non_negative(nu_min, "nu_min")
    if n_low == 0:
        return np.zeros(0)
    if rule not in ("paper", "equal"):
        raise ValueError(f"nu_split must be 'paper' or 'equal', got {rule!r}")
    rewards = np.array([abs(getattr(g, "mean_reward", 0.0)) for g in low])
    use_paper_rule = rule == "paper" and np.all(rewards > 0.0)
    shares = 1.0 / np.sqrt(rewards) if use_paper_rule else np.ones(n_low)
    return total * shares / shares.sum()


def check_clusters(clusters: object, name: str, dim: int) -> list[Gaussian]:
    """``clusters`` as a list of Gaussians of dimension ``dim`` (a ValueError naming ``name`` otherwise)."""
    if clusters is None or isinstance(clusters, (Gaussian, str, bytes)) or not isinstance(clusters, Sequence):
        raise ValueError(f"{name} must be a sequence of Gaussian clusters, got {type(clusters).__name__}")
    for index, cluster in enumerate(clusters):
        if not isinstance(cluster, Gaussian):
            raise ValueError(f"{name}[{index}] must be a Gaussian, got {type(cluster).__name__}")
        if cluster.dim != dim:
            raise ValueError(f"{name}[{index}] has dimension {cluster.dim}, expected the policy's {dim}")
    return list(clusters)


def _cluster_log_densities(thetas: np.ndarray, clusters: Sequence[Gaussian]) -> np.ndarray:
    if not clusters:
        return np.zeros((thetas.shape[0], 0))
    return np.column_stack([g.logpdf(thetas) for g in clusters])


@dataclass
class _Batch:
    """What every solve on one batch shares; the KL guard re-solves the same batch several times."""

    thetas: np.ndarray
    policy: Gaussian
    epsilon: float
    log_q: np.ndarray
    log_sampling: np.ndarray  # log p
    log_ratio: np.ndarray  # log q − log p
    scaled: np.ndarray  # rewards normalised to [−1, 0]
    scale: float
    _reps_eta: float | None = None

    @property
    def reps_eta(self) -> float:
        """REPS' normalised temperature, solved once: DREPS starts from it and its fallbacks reuse it."""
        if self._reps_eta is None:
            self._reps_eta = solve_normalised_eta(self.scaled, self.epsilon, self.log_ratio)
        return self._reps_eta


def _prepare(
    thetas: np.ndarray,
    rewards: np.ndarray,
    policy: Gaussian,
    epsilon: float,
    log_sampling: object,
    log_policy: np.ndarray | None = None,
) -> _Batch:
    """A :class:`_Batch` from validated samples (``log_sampling`` is checked here; None: the policy)."""
    if log_policy is not None:
        log_policy = check_log_ratio(log_policy, rewards.size, "log_policy")
    log_q = within_reach(policy, thetas, log_policy)
    log_p = check_log_ratio(log_sampling, rewards.size, "log_sampling")
    log_p = log_q if log_p is None else log_p
    scaled, _, scale = normalise_rewards(rewards)
    return _Batch(thetas, policy, epsilon, log_q, log_p, log_q - log_p, scaled, scale)


@dataclass(frozen=True)
class _Clusters:
    """The clusters' log-densities at the samples and their curvature-row entries, per side."""

    log_low: np.ndarray  # (N, L)
    log_high: np.ndarray  # (N, H)
    curvature_low: np.ndarray
    curvature_high: np.ndarray

    @classmethod
    def of(cls, batch: _Batch, low: Sequence[Gaussian], high: Sequence[Gaussian]) -> _Clusters:
        return cls(
            _cluster_log_densities(batch.thetas, low),
            _cluster_log_densities(batch.thetas, high),
            *_curvature_entries(batch.policy, low, high),
        )

    def restricted(self, use_low: bool, use_high: bool) -> _Clusters:
        """The same clusters with one side or both dropped (the KL guard's later rungs)."""
        return _Clusters(
            self.log_low if use_low else self.log_low[:, :0],
            self.log_high if use_high else self.log_high[:, :0],
            self.curvature_low if use_low else self.curvature_low[:0],
            self.curvature_high if use_high else self.curvature_high[:0],
        )


def dreps_weights(
    thetas: np.ndarray,
    rewards: np.ndarray,
    policy: Gaussian,
    low: Sequence[Gaussian],
    high: Sequence[Gaussian],
    epsilon: float,
    xi: float,
    chi: float,
    nu_min: float | Sequence[float],
    log_sampling: np.ndarray | None = None,
    nu_split: NuSplit = "paper",
) -> tuple[np.ndarray, dict[str, Any]]:
    """DREPS sample weights ``d = softmax(s)`` (eq. 9, corrected) and the solved multipliers.

    ``log_sampling[k] = log p(θ_k)`` for the density the samples came from (None: the policy itself).
    ``info`` holds ``eta``, ``nu`` and ``omega`` (arrays, reward units), ``success`` and ``message``.
    With no clusters this is exactly :func:`dreps_gym.reps_weights` (the dual reduces to REPS').
    """
    thetas, rewards = check_samples(thetas, rewards, policy.dim)
    low, high = check_clusters(low, "low", policy.dim), check_clusters(high, "high", policy.dim)
    epsilon = check_positive(epsilon, "epsilon", MAX_KL)
    xi, chi = check_within(xi, "xi", 0.0, MAX_KL), check_within(chi, "chi", 0.0, MAX_KL)
    nu_floor = split_nu_min(nu_min, low, nu_split)
    batch = _prepare(thetas, rewards, policy, epsilon, log_sampling)
    return _batch_weights(batch, _Clusters.of(batch, low, high), xi, chi, nu_floor)


def _batch_weights(
    batch: _Batch,
    clusters: _Clusters,
    xi: float | np.ndarray,
    chi: float | np.ndarray,
    nu_floor: np.ndarray,
) -> tuple[np.ndarray, dict[str, Any]]:
    """:func:`dreps_weights` on a prepared batch (``nu_floor`` has one entry per repulsor)."""
    n_low, n_high = clusters.log_low.shape[1], clusters.log_high.shape[1]
    if n_low == 0 and n_high == 0:
        weights = weights_at_eta(batch.scaled, batch.log_ratio, batch.reps_eta)
        info = {"eta": batch.reps_eta * batch.scale, "nu": np.zeros(0), "omega": np.zeros(0)}
        return weights, {**info, "success": True, "message": "reps"}
    row = np.concatenate([[1.0 - CURVATURE_MARGIN], clusters.curvature_low, clusters.curvature_high])
    dual = _build_dual(
        batch.scaled,
        batch.log_q,
        batch.log_sampling,
        clusters.log_low,
        clusters.log_high,
        batch.epsilon,
        xi,
        chi,
        row,
    )
    multipliers, success, message = _solve(dual, batch.reps_eta, nu_floor, n_high)
    if multipliers is None:
        weights = weights_at_eta(batch.scaled, batch.log_ratio, batch.reps_eta)
        info = {"eta": batch.reps_eta * batch.scale, "nu": np.zeros(n_low), "omega": np.zeros(n_high)}
        return weights, {**info, "success": False, "message": message}
    info = {
        "eta": float(multipliers[0]) * batch.scale,
        "nu": _in_reward_units(multipliers[1 : 1 + n_low], batch.scale),
        "omega": _in_reward_units(multipliers[1 + n_low :], batch.scale),
        "success": success,
        "message": message,
    }
    return dual.weights(multipliers), info


def _in_reward_units(multipliers: np.ndarray, scale: float) -> np.ndarray:
    """Normalised multipliers times the reward range; a zero stays zero when the range overflowed."""
    if np.isfinite(scale):
        return multipliers * scale
    return np.where(multipliers > 0.0, np.inf, 0.0)


def _solve(
    dual: _Dual, eta_reps: float, nu_floor: np.ndarray, n_high: int
) -> tuple[np.ndarray | None, bool, str]:
    """Minimise the normalised dual under the bounds, Λ ≥ LAMBDA_MIN and the curvature row.

    Active-set Newton (:mod:`dreps_gym.active_set`) first; SLSQP if it does not converge, unless the
    dual's derivatives overflowed (no solver can use them): then the caller falls back to REPS' weights.

    Starts from REPS' normalised temperature ``eta_reps`` (shifted so that Λ equals it), ν at its floor
    and ω at zero. Returns ``(None, False, reason)`` when no finite point comes out.
    """
    eta_reps = 1.0 if not np.isfinite(eta_reps) else min(eta_reps, MULTIPLIER_MAX / 2)
    # Smallest η meeting the curvature row with ν at its floor and ω = 0 (the row's η coefficient is 1 − κ).
    curvature_eta = -float(dual.curvature_row[1 : 1 + nu_floor.size] @ nu_floor) / dual.curvature_row[0]
    start_eta = max(eta_reps + nu_floor.sum(), 1.01 * curvature_eta + LAMBDA_MIN)
    start = np.concatenate([[start_eta], nu_floor, np.zeros(n_high)])
    bounds = [(ETA_MIN, MULTIPLIER_MAX)] + [(lo, max(lo, MULTIPLIER_MAX)) for lo in nu_floor]
    bounds += [(0.0, MULTIPLIER_MAX)] * n_high
    rows, offsets = _constraint_rows(dual, bounds)
    attractor_rows = range(1 + nu_floor.size, start.size)  # ω ≥ 0: attractors usually pull (ω > 0)
    point, success, message = minimize_active_set(
        dual.evaluate, start, rows, offsets, released=attractor_rows, stop=_on_box
    )
    if message in (NON_FINITE, EVALUATION_LIMIT):  # the caller falls back to REPS' weights
        return None, False, f"dual solver stopped: {message}"
    if message == STOPPED:  # a multiplier reached its box: _checked_solution reports it infeasible
        return _checked_solution(dual, point, bounds, True, "converged")
    if not success:  # a robust general-purpose solver as the second opinion
        try:
            point, success, message = _solve_slsqp(dual, start, bounds)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as err:
            return None, False, f"solver raised {type(err).__name__}: {err}"
    return _checked_solution(dual, point, bounds, success, message)


def _on_box(multipliers: np.ndarray) -> bool:
    """Whether a multiplier has reached its box, where :func:`_checked_solution` calls a solution
    infeasible: the solve can stop there, as a dual unbounded below (infeasible sampled constraints)
    does not come back from its box. Measured on the 211 solves of 120 ``tell`` calls on the two rewards
    of ``benchmarks/bench_speed.py``: none of the 66 that reached it came back, and stopping there saves
    a fifth of the dual's evaluations."""
    return float(multipliers.max()) >= _BOXED * MULTIPLIER_MAX


def _constraint_rows(dual: _Dual, bounds: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """All constraints as ``rows @ c ≥ offsets``: lower and upper bounds, Λ ≥ δ, the curvature row."""
    size = len(bounds)
    rows = np.zeros((2 * size + 2, size))
    rows[:size].flat[:: size + 1] = 1.0
    rows[size : 2 * size].flat[:: size + 1] = -1.0
    rows[-2], rows[-1] = dual.signs, dual.curvature_row
    offsets = np.array([b[0] for b in bounds] + [-b[1] for b in bounds] + [LAMBDA_MIN, 0.0])
    return rows, offsets


def _solve_slsqp(
    dual: _Dual, start: np.ndarray, bounds: list[tuple[float, float]]
) -> tuple[np.ndarray, bool, str]:
    constraints = [
        {"type": "ineq", "fun": lambda c: float(dual.signs @ c) - LAMBDA_MIN, "jac": lambda c: dual.signs},
        {"type": "ineq", "fun": lambda c: float(dual.curvature_row @ c), "jac": lambda c: dual.curvature_row},
    ]
    result = minimize(
        dual,
        start,
        jac=True,
        method="SLSQP",
        bounds=bounds,
        constraints=constraints,
        options={"maxiter": 200, "ftol": 1e-12},
    )
    return np.asarray(result.x, dtype=np.float64), bool(result.success), str(result.message)


def _checked_solution(
    dual: _Dual, point: np.ndarray, bounds: list[tuple[float, float]], success: bool, message: str
) -> tuple[np.ndarray | None, bool, str]:
    """Reject non-finite points and flag multipliers stuck on their box (infeasible sampled constraints)."""
    if not np.isfinite(point).all() or not float(dual.signs @ point) > 0.0:
        return None, False, f"solver returned a non-finite point ({message})"
    point = np.clip(point, [b[0] for b in bounds], [b[1] for b in bounds])
    if not np.isfinite(dual(point)[0]):
        return None, False, f"dual is not finite at the solution ({message})"
    if _on_box(point):
        return (
            point,
            False,
            "infeasible: the multipliers reached their bound (the sampled constraints cannot hold)",
        )
    return point, success, message


# ---------------------------------------------------------------------------------------------- update
def _effective_sample_size(weights: np.ndarray) -> float:
    return 1.0 / float(weights @ weights)


def _interpolate_into_bound(old: Gaussian, new: Gaussian, bound: float) -> tuple[Gaussian, float, float]:
    """Move from old toward new as far as KL(step ‖ old) ≤ bound allows; returns ``(step, t_cov, kl)``.

    Whitened by the old policy the candidate is N(δ, I + B) (δ = L⁻¹Δμ, B = L⁻¹ΔΣ L⁻ᵀ), and the KL of
    N(t_μ δ, I + t_Σ B) from N(0, I) splits exactly into a mean part ``½ t_μ²|δ|²`` and a covariance part
    ``½ Σ (t_Σ β − log(1 + t_Σ β))`` (β the eigenvalues of B). The two are stepped separately: the mean
    takes up to :data:`MEAN_SHARE` of the bound (all of its step if that fits), the covariance what is
    left. A noisy
    covariance fit — few samples for many parameters — then cannot stall the mean, which a common step
    would. Each part is monotone in its step; the covariance step is found by Newton's method from 1,
    aimed a hair under its budget so that it stops on the safe side. The closed-form split is exact
    only in real arithmetic, so :func:`_land_under` checks the result with :meth:`Gaussian.kl`.
    """
    delta = old.whiten(new.mean - old.mean)
    betas = _whitened_changes(old, new)
    mean_kl_full = 0.5 * float(delta @ delta)
    mean_budget = MEAN_SHARE * bound
    mean_step = 1.0 if mean_kl_full <= mean_budget else float(np.sqrt(mean_budget / mean_kl_full))
    cov_budget = bound - mean_step**2 * mean_kl_full
    target = cov_budget * (1.0 - _INTERPOLATION_MARGIN)

    beta_sum = float(betas.sum())

    def cov_kl_and_slope(step: float) -> tuple[float, float]:
        ratio = step * betas
        value = 0.5 * (step * beta_sum - float(np.log1p(ratio).sum()))
        return value, 0.5 * (beta_sum - float((betas / (1.0 + ratio)).sum()))

    cov_step = 1.0
    for _ in range(_INTERPOLATION_STEPS):  # Newton from the right: monotone for a convex increasing KL
        value, slope = cov_kl_and_slope(cov_step)
        if value <= cov_budget:
            break
        cov_step = max(cov_step - (value - target) / slope, 0.0) if slope > 0.0 else 0.0
    else:
        cov_step = 0.0
    return _land_under(old, new, mean_step, cov_step, bound)


def _whitened_changes(old: Gaussian, new: Gaussian) -> np.ndarray:
    """Eigenvalues β of ``B = L⁻¹(Σ' − Σ)L⁻ᵀ`` (the covariance change in the old policy's frame);
    for two diagonal policies the variance ratios minus one, O(D)."""
    if old.is_diagonal and new.is_diagonal:
        return new.variances / old.variances - 1.0
    half = solve_lower(old.chol, new.cov - old.cov)
    return symmetric_eigenvalues(solve_lower(old.chol, half.T), "the whitened covariance change")


def _land_under(
    old: Gaussian, new: Gaussian, mean_step: float, cov_step: float, bound: float
) -> tuple[Gaussian, float, float]:
    """The interpolated policy at these steps, both halved until its computed KL from old is ≤ bound;
    returns ``(policy, t_cov, KL)``.

    Rounding (the mean is stored to float64, the split KL formula is evaluated in floating point) can
    leave the first candidate a few ulps over the bound; halving restores it, and if 60 halvings do not
    (a mean move of one ulp already costs too much) the old policy itself (KL 0) is returned.
    """
    for _ in range(60):
        candidate = blend(old, new, mean_step, cov_step)
        kl = candidate.kl(old)
        if kl <= bound:
            return candidate, cov_step, kl
        mean_step, cov_step = 0.5 * mean_step, 0.5 * cov_step
    return old, 0.0, 0.0


def _sample_limited(attempt: Callable[[float, bool, bool], _Attempt], bound: float) -> bool:
    """True when the WMLE of plain REPS' weights already breaks the KL bound.

    That happens when there are too few samples for the dimension (the fitted covariance alone is far
    from the old one): then the excess is not the clusters' doing, weaker clusters cannot help, and the
    guard goes straight to interpolation.
    """
    return attempt(1.0, False, False).kl > bound


@dataclass(frozen=True)
class _Attempt:
    """One rung of the KL guard: the WMLE candidate, its weights, the solver's info and KL(candidate ‖ q).

    A rung whose dual failed is not fitted (its candidate is q, its KL infinite): it is never accepted.
    """

    candidate: Gaussian
    weights: np.ndarray
    info: dict[str, Any]
    kl: float


def update_policy(
    thetas: np.ndarray,
    rewards: np.ndarray,
    policy: Gaussian,
    *,
    low: Sequence[Gaussian] = (),
    high: Sequence[Gaussian] = (),
    epsilon: float = 0.5,
    xi: float = 5.0,
    chi: float = 1.0,
    nu_min: float | Sequence[float] = 0.0,
    log_sampling: np.ndarray | None = None,
    nu_split: NuSplit = "paper",
    kl_tolerance: float = KL_TOLERANCE,
    max_backtracks: int = MAX_BACKTRACKS,
    fit_rule: FitRule = PAPER_FIT,
    noise_margin: bool = False,
    log_policy: np.ndarray | None = None,
) -> tuple[Gaussian, dict[str, Any]]:
    """One REPS/DREPS policy update with the KL guard; returns ``(new policy, info)``.

    ``log_policy``: ``policy.logpdf(thetas)`` when the caller already has it (a strategy that keeps the
    log-densities of its reuse buffer), saving one density evaluation of every sample.

    ``noise_margin``: the clusters' KL bounds ξ and χ are raised, per cluster, by the KL that sampling
    noise alone puts between the policy and a cluster fitted to ``n_eff`` of its samples,
    ``D/(2 n_eff)`` (:func:`cluster_noise_margins`): without it a bound fixed in nats means less and less
    as D grows (at D = 84 an attractor of 8 members is ≈ 5 nats from the policy before any reward is
    seen, and KL(π ‖ g) ≤ χ = 1 pulls π to a cluster of noise).

    ``fit_rule`` projects the weighted samples onto the candidate policy (default: the paper's WMLE; see
    :mod:`dreps_gym.adaptation`); every rung below fits with it.

    The weights are fitted by WMLE and KL(new ‖ old) is checked against ε·(1 + kl_tolerance). When it is
    exceeded, or the dual solver failed, the guard goes down this ladder and reports the rung reached in
    ``info["guard"]``:

    - ``"none"``: the first solution fits;
    - ``"backtrack"``: ν_min and ξ scaled by ½, ¼, … (at most ``max_backtracks`` times) fit;
    - ``"attractors-only"``: the repulsive clusters dropped (ν = 0 for this update), as the paper does;
    - ``"reps"``: the attractors dropped too (plain REPS weights, whose dual cannot fail);
    - ``"interpolate"``: the last candidate moved toward the old policy until the KL bound holds, the
      mean and the covariance by separate steps (see :func:`_interpolate_into_bound`), a move that always
      exists; ``info["interpolation"]`` is the covariance's step.
    """
    thetas, rewards = check_samples(thetas, rewards, policy.dim)
    low, high = check_clusters(low, "low", policy.dim), check_clusters(high, "high", policy.dim)
    epsilon = check_positive(epsilon, "epsilon", MAX_KL)
    xi, chi = check_within(xi, "xi", 0.0, MAX_KL), check_within(chi, "chi", 0.0, MAX_KL)
    bound = epsilon * (1.0 + check_non_negative(kl_tolerance, "kl_tolerance"))
    max_backtracks = check_count(max_backtracks, "max_backtracks", 0, MAX_HALVINGS)
    nu_floor = split_nu_min(nu_min, low, nu_split)
    batch = _prepare(thetas, rewards, policy, epsilon, log_sampling, log_policy)
    clusters = _Clusters.of(batch, low, high)
    xis: float | np.ndarray = xi + cluster_noise_margins(low, policy.dim) if noise_margin else xi
    chis: float | np.ndarray = chi + cluster_noise_margins(high, policy.dim) if noise_margin else chi
    attempts: dict[tuple[float, bool, bool], _Attempt] = {}

    def attempt(scale: float, use_low: bool, use_high: bool) -> _Attempt:
        """Solve and fit one rung, once: the sample-limited test and the "reps" rung share theirs."""
        key = (scale if use_low else 1.0, use_low, use_high)
        if key not in attempts:
            floor = nu_floor * scale if use_low else nu_floor[:0]
            restricted = clusters.restricted(use_low, use_high)
            low_bounds = xis * scale if use_low or np.ndim(xis) == 0 else np.asarray(xis)[:0]
            high_bounds = chis if use_high or np.ndim(chis) == 0 else np.asarray(chis)[:0]
            weights, info = _batch_weights(batch, restricted, low_bounds, high_bounds, floor)
            if info["success"]:
                candidate = fit_rule.fit(thetas, weights, policy)
                attempts[key] = _Attempt(candidate, weights, info, candidate.kl(policy))
            else:  # never accepted, and the ladder ends on a rung without clusters, which cannot fail
                attempts[key] = _Attempt(policy, weights, info, np.inf)
        return attempts[key]

    has_low, has_high = bool(len(low)), bool(len(high))
    scales = [0.5**k for k in range(1, max_backtracks + 1)] if has_low else []
    ladder = [("none", 1.0, has_low, has_high)] + [("backtrack", s, True, has_high) for s in scales]
    if has_low:
        ladder.append(("attractors-only", 1.0, False, has_high))
    if has_high:
        ladder.append(("reps", 1.0, False, False))
    for index, (guard, scale, use_low, use_high) in enumerate(ladder):
        result = attempt(scale, use_low, use_high)
        if result.info["success"] and result.kl <= bound:
            return result.candidate, _report(result, result.candidate, result.kl, guard, scale, 1.0)
        if index == 0 and result.info["success"] and len(ladder) > 1 and _sample_limited(attempt, bound):
            break
    new_policy, step, kl = _interpolate_into_bound(policy, result.candidate, epsilon)
    return new_policy, _report(result, new_policy, kl, "interpolate", scale, step)


def cluster_noise_margins(clusters: Sequence[Gaussian], dim: int) -> np.ndarray:
    """``D/(2 n_eff)`` per cluster: the expected KL between a policy and the mean of ``n_eff`` of its own
    samples (the squared whitened distance of such a mean is D/n_eff on average). Clusters without an
    ``n_eff`` (a restart's memory repulsors) get 0."""
    return np.array([0.5 * dim / getattr(g, "n_eff", np.inf) for g in clusters], dtype=np.float64)


def _report(
    result: _Attempt, new_policy: Gaussian, kl: float, guard: str, scale: float, step: float
) -> dict[str, Any]:
    info, weights = result.info, result.weights
    return {
        "kl": kl,
        "kl_fit": result.kl,
        "eta": float(info["eta"]),
        "nu": np.asarray(info["nu"], dtype=np.float64),
        "omega": np.asarray(info["omega"], dtype=np.float64),
        "n_low": int(np.size(info["nu"])),
        "n_high": int(np.size(info["omega"])),
        "guard": guard,
        "backtrack_scale": scale,
        "interpolation": step,
        "success": bool(info["success"]),
        "message": str(info["message"]),
        "ess": _effective_sample_size(weights),
        "entropy": new_policy.entropy(),
        "weights": weights,
    }
