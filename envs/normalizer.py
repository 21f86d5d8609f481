"""Running mean and variance of observations (ARS V2's normaliser), exact and overflow-free at any scale.

Chan et al.'s merge adds ``δ² · n_a n_b / n`` to the sum of squared deviations M2, and the per-batch M2
is a sum of squares: both overflow float64 once observations pass ~10¹⁵⁴, although the standard
deviation itself (what the policy divides by) is still representable. So M2 is kept in units of a
per-dimension power of two ``unit``: ``M2 = m2 · unit²``. Scaling by a power of two is exact in floating
point, and the unit stays 1 until values pass 2⁴⁰⁰ (~10¹²⁰), so ordinary observations give bit for bit
the statistics of the plain formula.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dreps_gym.limits import MAX_COUNT

#: Magnitudes up to this stay in units of 1 (their squares, times any realistic count, cannot overflow).
_PLAIN = 2.0**400
#: Largest sum of squared deviations per observation, in units: a deviation is below 2⁴⁰² in units of 1
#: (values up to 2⁴⁰⁰, or below 4 in larger units), so ``m2 ≤ count · 2⁸⁰⁴``, and with ``count`` at most
#: :data:`dreps_gym.limits.MAX_COUNT` every later merge stays finite.
_M2_PER_OBSERVATION = 2.0**804


def unit_for(magnitude: np.ndarray) -> np.ndarray:
    """1 where ``magnitude`` ≤ 2⁴⁰⁰, else a power of two within a factor 2 below it (per dimension),
    so that values divided by it lie in (−2, 2) (the power at or above 1.8·10³⁰⁸ would be inf)."""
    magnitude = np.asarray(magnitude, dtype=np.float64)
    exponent = np.frexp(np.where(magnitude > _PLAIN, magnitude, 1.0))[1]
    return np.where(magnitude > _PLAIN, np.ldexp(1.0, exponent - 1), 1.0)


def observation_statistics(states: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(count, mean, m2, unit)`` of the rows of ``states``, M2 = m2 · unit² (see the module doc)."""
    if not np.all(np.isfinite(states)):
        raise ValueError("observations must be finite")
    unit = unit_for(np.abs(states).max(axis=0))
    scaled = states / unit
    mean = scaled.mean(axis=0)
    return float(len(states)), mean * unit, ((scaled - mean) ** 2).sum(axis=0), unit


class RunningNormalizer:
    """Running ``(count, mean, m2, unit)`` of observations, merged with Chan et al.'s formula."""

    def __init__(self, dim: int) -> None:
        self.count = 0.0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)
        self.unit = np.ones(dim)

    def scale(self) -> tuple[np.ndarray, np.ndarray]:
        """``(μ, σ)`` to normalise with; σ = 1 where the variance is (nearly) zero, as in ARS."""
        if self.count < 2:
            return np.zeros_like(self.mean), np.ones_like(self.mean)
        std = self.unit * np.sqrt(self.m2 / self.count)
        return self.mean.copy(), np.where(std < 1e-8, 1.0, std)

    def merge(self, count: float, mean: np.ndarray, m2: np.ndarray, unit: Any = 1.0) -> None:
        """Add the statistics of another set of observations (its M2 is ``m2 · unit²``)."""
        if count <= 0:
            return
        unit = np.broadcast_to(np.asarray(unit, dtype=np.float64), self.mean.shape)
        common = np.maximum.reduce([self.unit, unit, unit_for(np.maximum(np.abs(mean), np.abs(self.mean)))])
        total = self.count + count
        delta = mean / common - self.mean / common
        own, other = (self.unit / common) ** 2, (unit / common) ** 2
        self.m2 = self.m2 * own + m2 * other + delta**2 * (self.count * count / total)
        self.mean = (self.mean / common + delta * (count / total)) * common
        self.count, self.unit = total, common

    def get_state(self) -> dict[str, np.ndarray]:
        state = {"count": np.array(self.count), "mean": self.mean, "m2": self.m2, "unit": self.unit}
        return {key: np.array(value) for key, value in state.items()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`'s arrays; a state saved before ``unit`` existed has units of 1."""
        try:
            count = float(np.asarray(state["count"]))
            mean = np.array(state["mean"], dtype=np.float64)
            m2 = np.array(state["m2"], dtype=np.float64)
            unit = np.array(state.get("unit", np.ones_like(mean)), dtype=np.float64)
        except (KeyError, TypeError) as err:
            raise ValueError(f"normalizer state must map count, mean and m2 to numbers: {err}") from None
        if mean.shape != self.mean.shape or m2.shape != self.mean.shape or unit.shape != self.mean.shape:
            raise ValueError(f"normalizer state: mean, m2 and unit must have shape {self.mean.shape}")
        powers = np.all(np.isfinite(unit)) and np.all(unit >= 1.0) and np.all(np.frexp(unit)[0] == 0.5)
        if not (np.isfinite(count) and count >= 0 and np.all(np.isfinite(mean)) and np.all(m2 >= 0)):
            raise ValueError("normalizer state: count must be >= 0, mean finite and m2 finite and >= 0")
        if not (powers and np.all(np.isfinite(m2))):
            raise ValueError("normalizer state: unit must hold powers of two >= 1 and m2 be finite")
        if not (count <= MAX_COUNT and count.is_integer() and np.all(m2 <= count * _M2_PER_OBSERVATION)):
            raise ValueError(
                "normalizer state: count must be a whole number of observations in [0, 2**53] and m2 at "
                f"most count * 2**804, got count {count:g} and m2 up to {float(m2.max(initial=0.0)):g}"
            )
        if not np.all(np.abs(mean) <= 2.0 * np.maximum(unit, _PLAIN)):
            raise ValueError("normalizer state: mean must lie within twice its unit (or 2**401)")
        self.count, self.mean, self.m2, self.unit = count, mean, m2, unit
