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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import minimize
from scipy.special import logsumexp, softmax

from dreps_gym.gaussian import Gaussian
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
_INTERPOLATION_STEPS = 20


@dataclass(frozen=True)
class _Dual:
    """The DREPS dual for fixed samples, as ``h(c)`` and its gradient (see the module docstring)."""

    features: np.ndarray  # M, (N, 1 + L + H)
    signs: np.ndarray  # σ
    linear: np.ndarray  # b
    rewards: np.ndarray
    log_sampling: np.ndarray
    whitened_precisions: np.ndarray  # A_i, (L + H, D, D), for the normalisability constraint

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

    def curvature(self, multipliers: np.ndarray) -> tuple[float, np.ndarray]:
        """``λ_min(M̃(c)) − κΛ(c)`` and its gradient: ≥ 0 keeps π normalisable (see :data:`CURVATURE_MARGIN`).

        ``M̃(c) = η I + Σ_i σ_i c_i A_i`` is the precision of π's Gaussian part times Λ, whitened by q
        (``A_i = Lᵀ Σ_i⁻¹ L``, ``Σ_q = L Lᵀ``); the rewards add at most a linear tilt on these tasks.
        """
        cluster_signs = self.signs[1:]
        matrix = multipliers[0] * np.eye(self.whitened_precisions.shape[1]) + np.tensordot(
            cluster_signs * multipliers[1:], self.whitened_precisions, axes=1
        )
        eigvals, eigvecs = np.linalg.eigh(matrix)
        lowest = eigvecs[:, 0]
        directional = np.einsum("i,kij,j->k", lowest, self.whitened_precisions, lowest)
        gradient = np.concatenate([[1.0], cluster_signs * directional]) - CURVATURE_MARGIN * self.signs
        return float(eigvals[0]) - CURVATURE_MARGIN * float(self.signs @ multipliers), gradient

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
    whitened_precisions: np.ndarray | None = None,
) -> _Dual:
    n_low, n_high = log_low.shape[1], log_high.shape[1]
    if whitened_precisions is None:
        whitened_precisions = np.zeros((n_low + n_high, 1, 1))
    return _Dual(
        features=np.column_stack([log_q, -log_low, log_high]),
        signs=np.concatenate([[1.0], -np.ones(n_low), np.ones(n_high)]),
        linear=np.concatenate([[epsilon], -xi * np.ones(n_low), chi * np.ones(n_high)]),
        rewards=rewards,
        log_sampling=log_p,
        whitened_precisions=whitened_precisions,
    )


def whitened_precisions(policy: Gaussian, clusters: Sequence[Gaussian]) -> np.ndarray:
    """``A_i = Lᵀ Σ_i⁻¹ L`` per cluster (L the policy's Cholesky factor): its precision in q's frame."""
    if not clusters:
        return np.zeros((0, policy.dim, policy.dim))
    stacked = []
    for cluster in clusters:
        half = solve_triangular(cluster.chol, policy.chol, lower=True, check_finite=False)
        stacked.append(half.T @ half)
    return np.stack(stacked)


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
        whitened_precisions(policy, [*low, *high]),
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
    """Minimise the normalised dual with SLSQP under the bounds and Λ ≥ LAMBDA_MIN.

    Starts from REPS' temperature (shifted so that Λ equals it), ν at its floor and ω at zero.
    Returns ``(None, False, reason)`` when no finite point comes out.
    """
    eta_reps = solve_normalised_eta(scaled, epsilon, log_ratio)
    eta_reps = 1.0 if not np.isfinite(eta_reps) else min(eta_reps, MULTIPLIER_MAX / 2)
    n_low = nu_floor.size
    sharpest = np.array([np.linalg.eigvalsh(a)[-1] for a in dual.whitened_precisions[:n_low]])
    curvature_eta = float(nu_floor @ np.maximum(sharpest - CURVATURE_MARGIN, 0.0)) / (1.0 - CURVATURE_MARGIN)
    start_eta = max(eta_reps + nu_floor.sum(), 1.01 * curvature_eta + LAMBDA_MIN)
    start = np.concatenate([[start_eta], nu_floor, np.zeros(n_high)])
    bounds = [(ETA_MIN, MULTIPLIER_MAX)] + [(lo, max(lo, MULTIPLIER_MAX)) for lo in nu_floor]
    bounds += [(0.0, MULTIPLIER_MAX)] * n_high
    constraints = [
        {"type": "ineq", "fun": lambda c: float(dual.signs @ c) - LAMBDA_MIN, "jac": lambda c: dual.signs},
        {"type": "ineq", "fun": lambda c: dual.curvature(c)[0], "jac": lambda c: dual.curvature(c)[1]},
    ]
    try:
        result = minimize(
            dual,
            start,
            jac=True,
            method="SLSQP",
            bounds=bounds,
            constraints=constraints,
            options={"maxiter": 200, "ftol": 1e-12},
        )
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as err:
        return None, False, f"solver raised {type(err).__name__}: {err}"
    point = np.asarray(result.x, dtype=np.float64)
    if not np.all(np.isfinite(point)) or not float(dual.signs @ point) > 0.0:
        return None, False, f"solver returned a non-finite point ({result.message})"
    point = np.clip(point, [b[0] for b in bounds], [b[1] for b in bounds])
    if not np.isfinite(dual(point)[0]):
        return None, False, f"dual is not finite at the solution ({result.message})"
    if np.any(point >= 0.99 * MULTIPLIER_MAX):
        return (
            point,
            False,
            "infeasible: the multipliers reached their bound (the sampled constraints cannot hold)",
        )
    return point, bool(result.success), str(result.message)


# ---------------------------------------------------------------------------------------------- update
def _effective_sample_size(weights: np.ndarray) -> float:
    return float(1.0 / np.sum(weights**2))


def _fit(thetas: np.ndarray, weights: np.ndarray, policy: Gaussian) -> Gaussian:
    """WMLE with an eigenvalue floor tied to the old policy's scale, so degenerate weights stay PD."""
    floor = 1e-12 * float(np.linalg.eigvalsh(policy.cov)[-1])
    return Gaussian.fit(thetas, weights, min_eig=floor)


def _interpolate_into_bound(old: Gaussian, new: Gaussian, bound: float) -> tuple[Gaussian, float]:
    """The largest step t ∈ [0, 1] from old toward new (bisection) with KL(step ‖ old) ≤ bound."""
    feasible, infeasible = 0.0, 1.0
    for _ in range(_INTERPOLATION_STEPS):
        middle = 0.5 * (feasible + infeasible)
        if old.interpolate(new, middle).kl(old) <= bound:
            feasible = middle
        else:
            infeasible = middle
    return (old.interpolate(new, feasible) if feasible > 0.0 else old), feasible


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
    - ``"interpolate"``: the last candidate moved toward the old policy until the KL bound holds (a step
      that always exists, since KL → 0 as the step shrinks); ``info["interpolation"]`` is the step;
    - ``"keep"``: not even a tiny step fits numerically; the old policy is kept.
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
    ladder = [("none", 1.0, low)] + [("backtrack", s, low) for s in scales]
    if low:
        ladder.append(("attractors-only", 1.0, []))
    if high:
        ladder.append(("reps", 1.0, []))
    for guard, scale, repulsors in ladder:
        attractors = [] if guard == "reps" else high
        candidate, weights, info = attempt(scale, repulsors, attractors)
        kl = candidate.kl(policy)
        if info["success"] and kl <= bound:
            return candidate, _report(
                info, weights, candidate, kl, kl, guard, scale, 1.0, repulsors, attractors
            )
    kl_fit = candidate.kl(policy)
    new_policy, step = _interpolate_into_bound(policy, candidate, epsilon)
    guard = "interpolate" if step > 0.0 else "keep"
    report = _report(
        info, weights, new_policy, new_policy.kl(policy), kl_fit, guard, scale, step, repulsors, attractors
    )
    return new_policy, report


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
