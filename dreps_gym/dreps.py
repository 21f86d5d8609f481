"""DREPS (DESIGN §5): the corrected dual, its constrained solver, and the KL-guarded policy update.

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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import minimize

from dreps_gym.active_set import minimize_active_set
from dreps_gym.gaussian import Gaussian
from dreps_gym.numerics import logsumexp, softmax, solve_lower
from dreps_gym.reps import normalise_rewards, reps_weights, solve_normalised_eta
from dreps_gym.validation import check_log_ratio, check_non_negative, check_positive, check_samples

NuSplit = Literal["paper", "equal"]
#: Smallest admissible Λ = η + ω − ν, in normalised reward units.
LAMBDA_MIN = 1e-6
#: Box on the normalised multipliers: where the sampled constraints are infeasible the dual is unbounded.
MULTIPLIER_MAX = 1e4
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
        temperature = float(self.signs @ multipliers)
        if not temperature > 0.0:
            return np.inf, np.full_like(multipliers, np.nan)
        scaled = (self.features @ multipliers + self.rewards) / temperature
        exponents = scaled - self.log_sampling
        log_mean = float(logsumexp(exponents)) - np.log(exponents.size)
        weights = softmax(exponents)
        value = float(self.linear @ multipliers) + temperature * log_mean
        gradient = (
            self.linear + self.signs * log_mean + weights @ self.features - self.signs * (weights @ scaled)
        )
        return value, gradient

    def hessian(self, multipliers: np.ndarray) -> np.ndarray:
        """∇²h = J_cᵀ diag(d) J_c / Λ with ``J = M − (A/Λ) σᵀ`` and ``J_c`` its d-weighted centring (PSD)."""
        temperature = float(self.signs @ multipliers)
        scaled = (self.features @ multipliers + self.rewards) / temperature
        weights = softmax(scaled - self.log_sampling)
        jacobian = self.features - np.outer(scaled, self.signs)
        centred = jacobian - weights @ jacobian
        return (centred * weights[:, None]).T @ centred / temperature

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
    xi: float,
    chi: float,
    curvature: np.ndarray | None = None,
) -> _Dual:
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
    stacked = []
    for cluster in clusters:
        half = solve_lower(cluster.chol, policy.chol)
        stacked.append(half.T @ half)
    return np.stack(stacked) if stacked else np.zeros((0, policy.dim, policy.dim))


def curvature_row(policy: Gaussian, low: Sequence[Gaussian], high: Sequence[Gaussian]) -> np.ndarray:
    """Row k of the linear constraint ``k·c ≥ 0`` that keeps π normalisable with margin κ.

    π's Gaussian part has whitened precision ``M̃(c)/Λ`` with ``M̃ = ηI − Σ ν_i A_i + Σ ω_i A_i``. The
    requirement ``λ_min(M̃) ≥ κΛ`` is implied (Weyl's inequality) by
    ``η(1 − κ) − Σ ν_i (λ_max(A_i) − κ) + Σ ω_i (λ_min(A_i) − κ) ≥ 0``: linear, so the dual keeps
    linear constraints only, at the price of being conservative when several clusters point different ways.
    """
    extremes = [np.linalg.eigvalsh(a)[[0, -1]] for a in whitened_precisions(policy, [*low, *high])]
    sharpest = np.array([e[1] for e in extremes[: len(low)]])
    flattest = np.array([e[0] for e in extremes[len(low) :]])
    return np.concatenate(
        [[1.0 - CURVATURE_MARGIN], -(sharpest - CURVATURE_MARGIN), flattest - CURVATURE_MARGIN]
    )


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
        values = np.asarray(nu_min, dtype=np.float64)
        if values.shape != (n_low,) or np.any(values < 0) or not np.all(np.isfinite(values)):
            raise ValueError(f"nu_min must be a number or {n_low} non-negative numbers, got {nu_min!r}")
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


def _cluster_log_densities(thetas: np.ndarray, clusters: Sequence[Gaussian]) -> np.ndarray:
    if not clusters:
        return np.zeros((thetas.shape[0], 0))
    return np.column_stack([g.logpdf(thetas) for g in clusters])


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
    epsilon = check_positive(epsilon, "epsilon")
    xi, chi = check_non_negative(xi, "xi"), check_non_negative(chi, "chi")
    log_p = check_log_ratio(log_sampling, rewards.size, "log_sampling")
    nu_floor = split_nu_min(nu_min, low, nu_split)
    log_q = policy.logpdf(thetas)
    log_p = log_q if log_p is None else log_p
    if not low and not high:
        weights, eta = reps_weights(rewards, epsilon, log_q - log_p)
        info = {"eta": eta, "nu": np.zeros(0), "omega": np.zeros(0), "success": True, "message": "reps"}
        return weights, info
    scaled, _, scale = normalise_rewards(rewards)
    dual = _build_dual(
        scaled,
        log_q,
        log_p,
        _cluster_log_densities(thetas, low),
        _cluster_log_densities(thetas, high),
        epsilon,
        xi,
        chi,
        curvature_row(policy, low, high),
    )
    multipliers, success, message = _solve(dual, scaled, epsilon, log_q - log_p, nu_floor, len(high))
    if multipliers is None:
        weights, eta = reps_weights(rewards, epsilon, log_q - log_p)
        info = {"eta": eta, "nu": np.zeros(len(low)), "omega": np.zeros(len(high))}
        return weights, {**info, "success": False, "message": message}
    n_low = len(low)
    info = {
        "eta": float(multipliers[0]) * scale,
        "nu": multipliers[1 : 1 + n_low] * scale,
        "omega": multipliers[1 + n_low :] * scale,
        "success": success,
        "message": message,
    }
    return dual.weights(multipliers), info


def _solve(
    dual: _Dual,
    scaled: np.ndarray,
    epsilon: float,
    log_ratio: np.ndarray,
    nu_floor: np.ndarray,
    n_high: int,
) -> tuple[np.ndarray | None, bool, str]:
    """Minimise the normalised dual under the bounds, Λ ≥ LAMBDA_MIN and the curvature row.

    Active-set Newton (:mod:`dreps_gym.active_set`) first; SLSQP if it does not converge.

    Starts from REPS' temperature (shifted so that Λ equals it), ν at its floor and ω at zero.
    Returns ``(None, False, reason)`` when no finite point comes out.
    """
    eta_reps = solve_normalised_eta(scaled, epsilon, log_ratio)
    eta_reps = 1.0 if not np.isfinite(eta_reps) else min(eta_reps, MULTIPLIER_MAX / 2)
    # Smallest η meeting the curvature row with ν at its floor and ω = 0 (the row's η coefficient is 1 − κ).
    curvature_eta = -float(dual.curvature_row[1 : 1 + nu_floor.size] @ nu_floor) / dual.curvature_row[0]
    start_eta = max(eta_reps + nu_floor.sum(), 1.01 * curvature_eta + LAMBDA_MIN)
    start = np.concatenate([[start_eta], nu_floor, np.zeros(n_high)])
    bounds = [(ETA_MIN, MULTIPLIER_MAX)] + [(lo, max(lo, MULTIPLIER_MAX)) for lo in nu_floor]
    bounds += [(0.0, MULTIPLIER_MAX)] * n_high
    rows, offsets = _constraint_rows(dual, bounds)
    point, success, message = minimize_active_set(dual, dual.hessian, start, rows, offsets)
    if not success:  # a robust general-purpose solver as the second opinion
        try:
            point, success, message = _solve_slsqp(dual, start, bounds)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as err:
            return None, False, f"solver raised {type(err).__name__}: {err}"
    return _checked_solution(dual, point, bounds, success, message)


def _constraint_rows(dual: _Dual, bounds: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """All constraints as ``rows @ c ≥ offsets``: lower and upper bounds, Λ ≥ δ, the curvature row."""
    size = len(bounds)
    rows = np.vstack([np.eye(size), -np.eye(size), dual.signs, dual.curvature_row])
    offsets = np.concatenate([[b[0] for b in bounds], [-b[1] for b in bounds], [LAMBDA_MIN, 0.0]])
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
    if not np.all(np.isfinite(point)) or not float(dual.signs @ point) > 0.0:
        return None, False, f"solver returned a non-finite point ({message})"
    point = np.clip(point, [b[0] for b in bounds], [b[1] for b in bounds])
    if not np.isfinite(dual(point)[0]):
        return None, False, f"dual is not finite at the solution ({message})"
    if np.any(point >= 0.99 * MULTIPLIER_MAX):
        return (
            point,
            False,
            "infeasible: the multipliers reached their bound (the sampled constraints cannot hold)",
        )
    return point, success, message


# ---------------------------------------------------------------------------------------------- update
def _effective_sample_size(weights: np.ndarray) -> float:
    return float(1.0 / np.sum(weights**2))


def _fit(thetas: np.ndarray, weights: np.ndarray, policy: Gaussian) -> Gaussian:
    """WMLE with an eigenvalue floor tied to the old policy's scale, so degenerate weights stay PD."""
    floor = 1e-12 * float(np.linalg.eigvalsh(policy.cov)[-1])
    return Gaussian.fit(thetas, weights, min_eig=floor)


def _interpolate_into_bound(old: Gaussian, new: Gaussian, bound: float) -> tuple[Gaussian, float]:
    """Move from old toward new as far as KL(step ‖ old) ≤ bound allows; returns ``(step, t_cov)``.

    Whitened by the old policy the candidate is N(δ, I + B) (δ = L⁻¹Δμ, B = L⁻¹ΔΣ L⁻ᵀ), and the KL of
    N(t_μ δ, I + t_Σ B) from N(0, I) splits exactly into a mean part ``½ t_μ²|δ|²`` and a covariance part
    ``½ Σ (t_Σ β − log(1 + t_Σ β))`` (β the eigenvalues of B). The two are stepped separately: the mean
    takes up to :data:`MEAN_SHARE` of the bound (all of its step if that fits), the covariance what is
    left. A noisy
    covariance fit — few samples for many parameters — then cannot stall the mean, which a common step
    would. Each part is monotone in its step; the covariance step is found by Newton's method from 1.
    """
    whiten = old.chol
    delta = solve_lower(whiten, new.mean - old.mean)
    half = solve_lower(whiten, new.cov - old.cov)
    betas = np.linalg.eigvalsh(solve_lower(whiten, half.T))
    mean_kl_full = 0.5 * float(delta @ delta)
    mean_budget = MEAN_SHARE * bound
    mean_step = 1.0 if mean_kl_full <= mean_budget else float(np.sqrt(mean_budget / mean_kl_full))
    cov_budget = bound - mean_step**2 * mean_kl_full

    def cov_kl_and_slope(step: float) -> tuple[float, float]:
        ratio = step * betas
        value = 0.5 * float((ratio - np.log1p(ratio)).sum())
        return value, 0.5 * float((betas - betas / (1.0 + ratio)).sum())

    cov_step = 1.0
    for _ in range(_INTERPOLATION_STEPS):  # Newton from the right: monotone for a convex increasing KL
        value, slope = cov_kl_and_slope(cov_step)
        if value <= cov_budget * (1.0 + 1e-9):
            break
        cov_step = max(cov_step - (value - cov_budget) / slope, 0.0) if slope > 0.0 else 0.0
    else:
        cov_step = 0.0
    mean = old.mean + mean_step * (new.mean - old.mean)
    cov = old.cov + cov_step * (new.cov - old.cov)
    return Gaussian(mean, cov), cov_step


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
) -> tuple[Gaussian, dict[str, Any]]:
    """One REPS/DREPS policy update with the KL guard; returns ``(new policy, info)``.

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
    epsilon = check_positive(epsilon, "epsilon")
    bound = epsilon * (1.0 + check_non_negative(kl_tolerance, "kl_tolerance"))
    low, high = list(low), list(high)

    def attempt(
        scale: float, repulsors: list[Gaussian], attractors: list[Gaussian]
    ) -> tuple[Gaussian, np.ndarray, dict[str, Any]]:
        floor = split_nu_min(nu_min, low, nu_split)[: len(repulsors)] * scale if repulsors else 0.0
        weights, info = dreps_weights(
            thetas,
            rewards,
            policy,
            repulsors,
            attractors,
            epsilon,
            xi * scale,
            chi,
            floor,
            log_sampling,
            nu_split,
        )
        return _fit(thetas, weights, policy), weights, info

    scales = [0.5**k for k in range(1, max_backtracks + 1)] if low else []
    ladder = [("none", 1.0, low, high)] + [("backtrack", s, low, high) for s in scales]
    if low:
        ladder.append(("attractors-only", 1.0, [], high))
    if high:
        ladder.append(("reps", 1.0, [], []))
    for index, (guard, scale, repulsors, attractors) in enumerate(ladder):
        candidate, weights, info = attempt(scale, repulsors, attractors)
        kl = candidate.kl(policy)
        if info["success"] and kl <= bound:
            return candidate, _report(
                info, weights, candidate, kl, kl, guard, scale, 1.0, repulsors, attractors
            )
        if index == 0 and info["success"] and len(ladder) > 1 and _sample_limited(attempt, policy, bound):
            break  # even plain REPS' fit exceeds the bound: weaker clusters cannot help, interpolate
    kl_fit = candidate.kl(policy)
    new_policy, step = _interpolate_into_bound(policy, candidate, epsilon)
    guard = "interpolate"
    report = _report(
        info, weights, new_policy, new_policy.kl(policy), kl_fit, guard, scale, step, repulsors, attractors
    )
    return new_policy, report


def _sample_limited(
    attempt: Callable[[float, list[Gaussian], list[Gaussian]], tuple[Gaussian, np.ndarray, dict[str, Any]]],
    policy: Gaussian,
    bound: float,
) -> bool:
    """True when the WMLE of plain REPS' weights already breaks the KL bound.

    That happens when there are too few samples for the dimension (the fitted covariance alone is far
    from the old one): then the excess is not the clusters' doing and the backtracking ladder is skipped.
    """
    candidate, _, _ = attempt(1.0, [], [])
    return candidate.kl(policy) > bound


def _report(
    info: dict[str, Any],
    weights: np.ndarray,
    new_policy: Gaussian,
    kl: float,
    kl_fit: float,
    guard: str,
    scale: float,
    step: float,
    repulsors: Sequence[Gaussian],
    attractors: Sequence[Gaussian],
) -> dict[str, Any]:
    nu = np.asarray(info["nu"], dtype=np.float64)[: len(repulsors)]
    omega = np.asarray(info["omega"], dtype=np.float64)
    return {
        "kl": kl,
        "kl_fit": kl_fit,
        "eta": float(info["eta"]),
        "nu": nu,
        "omega": omega,
        "n_low": len(repulsors),
        "n_high": len(attractors),
        "guard": guard,
        "backtrack_scale": scale,
        "interpolation": step,
        "success": bool(info["success"]),
        "message": str(info["message"]),
        "ess": _effective_sample_size(weights),
        "entropy": new_policy.entropy(),
        "weights": weights,
    }
