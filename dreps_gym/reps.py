"""REPS (``docs/theory.md``): the dual h(η), its solver, and the sample weights d_k ∝ q_k/p_k · exp(r_k/η).

The dual is homogeneous: scaling all rewards by c scales the optimal η by c. The solver therefore works
on rewards normalised to ``r̂ = (r − max r)/(max r − min r)`` ∈ [−1, 0] and rescales η at the end, which
makes it indifferent to rewards of 1e-8 or 1e8 scale and keeps every exponent ≤ 0.
"""

from __future__ import annotations

import numpy as np

from dreps_gym.numerics import logsumexp, shifted_exp, softmax, within_range
from dreps_gym.validation import check_log_ratio, check_positive, check_samples

#: Bracket of the normalised temperature η̂ = η / reward range searched by the solver.
ETA_BOUNDS = (1e-9, 1e9)
_NEWTON_TOL = 1e-13
_MAX_ITER = 200


def normalise_rewards(rewards: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Return ``(r̂, offset, scale)`` with ``r = offset + scale · r̂``, ``max r̂ = 0``, ``min r̂ = −1``.

    Flat rewards (zero range) give ``r̂ = 0`` and ``scale = 1``. A range beyond float64 is normalised
    without overflow (``r̂`` stays exact to rounding); its ``scale`` is then ``inf``.
    """
    values, lowest, top, factor = within_range(rewards)
    spread = top - lowest
    scale = spread if spread > 0.0 else 1.0
    return (values - top) / scale, top * factor, scale * factor


def reps_dual(
    eta: float, rewards: np.ndarray, epsilon: float, log_ratio: np.ndarray | None = None
) -> tuple[float, float]:
    """REPS' dual h(η) = ηε + η log((1/N) Σ_k exp(log_ratio_k + r_k/η)) and dh/dη, in reward units."""
    rewards = np.asarray(rewards, dtype=np.float64)
    log_ratio = np.zeros_like(rewards) if log_ratio is None else np.asarray(log_ratio, dtype=np.float64)
    top = float(rewards.max())
    exponents = log_ratio + (rewards - top) / eta
    log_mean = float(logsumexp(exponents)) - np.log(rewards.size)
    weights = softmax(exponents)
    value = eta * epsilon + top + eta * log_mean
    gradient = epsilon + log_mean - float(weights @ (rewards - top)) / eta
    return value, gradient


def _dual_slope(log_eta: float, scaled: np.ndarray, log_ratio: np.ndarray, epsilon: float) -> tuple:
    """dh/dη at η̂ = exp(log_eta) for normalised rewards, and its derivative in log η̂ (≥ 0: h is convex)."""
    eta = float(np.exp(log_eta))
    exponents = log_ratio + scaled / eta
    top, shifted, total = shifted_exp(exponents)
    mean_reward = float(shifted @ scaled) / total
    slope = epsilon + top + float(np.log(total / scaled.size)) - mean_reward / eta
    deviation = scaled - mean_reward
    variance = float(shifted @ (deviation * deviation)) / total
    return slope, variance / eta**2


def solve_normalised_eta(scaled: np.ndarray, epsilon: float, log_ratio: np.ndarray) -> float:
    """Minimise h(η̂) for normalised rewards: safeguarded Newton on dh/dη̂ = 0 in log η̂.

    h is convex in η, so dh/dη is increasing and has at most one root in the bracket ``ETA_BOUNDS``; a
    Newton step that leaves the current bracket is replaced by bisection. Only then is the slope at the
    bracket's outer end evaluated (a root beyond it means no root inside): returns ``inf`` when the rewards
    are flat or the slope never turns positive (the reward term has no effect: weights are the importance
    ratios), and ``ETA_BOUNDS[0]`` when it is positive already there.
    """
    if scaled.max() == scaled.min():
        return float("inf")
    outer_low, outer_high = float(np.log(ETA_BOUNDS[0])), float(np.log(ETA_BOUNDS[1]))
    low, high = outer_low, outer_high
    unchecked = {outer_low, outer_high}
    point = float(np.log(0.1))
    for _ in range(_MAX_ITER):
        slope, curvature = _dual_slope(point, scaled, log_ratio, epsilon)
        if abs(slope) < _NEWTON_TOL:
            break
        if slope > 0.0:
            high = point
        else:
            low = point
        step = slope / curvature if curvature > 1e-12 * abs(slope) else np.inf
        candidate = point - step
        if not low < candidate < high:
            end = high if candidate >= high else low
            if end in unchecked:
                unchecked.discard(end)
                end_slope, _ = _dual_slope(end, scaled, log_ratio, epsilon)
                if end == outer_high and end_slope <= 0.0:
                    return float("inf")
                if end == outer_low and end_slope >= 0.0:
                    return float(ETA_BOUNDS[0])
            candidate = 0.5 * (low + high)
        if abs(candidate - point) < 1e-15 * max(1.0, abs(point)):
            point = candidate
            break
        point = candidate
    return float(np.exp(point))


def reps_weights(
    rewards: np.ndarray, epsilon: float, log_ratio: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """REPS sample weights and temperature: ``(weights summing to 1, eta in reward units)``.

    ``log_ratio[k] = log q(θ_k) − log p(θ_k)`` corrects for samples drawn from another density p (reused
    rollouts); None means fresh samples from q. ``eta`` is ``inf`` for flat rewards, and when the
    temperature in reward units exceeds float64 (a reward range beyond it; the weights are still exact).
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    _, rewards = check_samples(np.zeros((rewards.size, 1)), rewards)
    epsilon = check_positive(epsilon, "epsilon")
    log_ratio = check_log_ratio(log_ratio, rewards.size, "log_ratio")
    log_ratio = np.zeros_like(rewards) if log_ratio is None else log_ratio
    scaled, _, scale = normalise_rewards(rewards)
    eta_hat = solve_normalised_eta(scaled, epsilon, log_ratio)
    return weights_at_eta(scaled, log_ratio, eta_hat), eta_hat * scale


def weights_at_eta(scaled: np.ndarray, log_ratio: np.ndarray, eta_hat: float) -> np.ndarray:
    """REPS' weights ``∝ exp(log_ratio + r̂/η̂)`` for normalised rewards (the importance ratios if η̂ = ∞)."""
    exponents = log_ratio if np.isinf(eta_hat) else log_ratio + scaled / eta_hat
    return softmax(exponents)
