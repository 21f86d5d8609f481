"""Input checks shared by the core: every error is a ``ValueError`` that names the offending argument.

Bad input must be refused before it can reach a solver, where it would otherwise surface much later as
a NaN policy.
"""

from __future__ import annotations

import numpy as np


def as_vector(value: object, name: str, size: int | None = None) -> np.ndarray:
    """A finite float64 1-D copy of ``value`` (of length ``size`` if given)."""
    arr = np.array(value, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if size is not None and arr.size != size:
        raise ValueError(f"{name} must have length {size}, got {arr.size}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def as_matrix(value: object, name: str, size: int | None = None) -> np.ndarray:
    """A finite float64 2-D copy of ``value``; square ``size × size`` if ``size`` is given."""
    arr = np.array(value, dtype=np.float64)
    if arr.ndim != 2 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 2-D array, got shape {arr.shape}")
    if size is not None and arr.shape != (size, size):
        raise ValueError(f"{name} must have shape ({size}, {size}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def check_samples(thetas: object, rewards: object, dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Validate a batch: ``thetas`` (n, D) and ``rewards`` (n,), both finite, n ≥ 1."""
    theta_arr = as_matrix(thetas, "thetas")
    if dim is not None and theta_arr.shape[1] != dim:
        raise ValueError(f"thetas must have {dim} columns (the policy's dimension), got {theta_arr.shape[1]}")
    reward_arr = np.array(rewards, dtype=np.float64)
    if reward_arr.ndim == 2 and 1 in reward_arr.shape:
        reward_arr = reward_arr.ravel()
    if reward_arr.shape != (theta_arr.shape[0],):
        raise ValueError(
            f"rewards must have shape ({theta_arr.shape[0]},) to match thetas, got {reward_arr.shape}"
        )
    if not np.isfinite(reward_arr).all():
        raise ValueError("rewards contain NaN or inf")
    return theta_arr, reward_arr


def check_weights(weights: object | None, n: int) -> np.ndarray:
    """Non-negative finite weights of length ``n``, normalised to sum to one (None: uniform)."""
    if weights is None:
        return np.full(n, 1.0 / n)
    arr = np.array(weights, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"weights must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all() or (arr < 0.0).any():
        raise ValueError("weights must be finite and non-negative")
    total = arr.sum()
    if not total > 0.0:
        raise ValueError("weights must not all be zero")
    return arr / total


def check_log_ratio(value: object | None, n: int, name: str) -> np.ndarray | None:
    """Optional per-sample log-density array of length ``n`` (finite)."""
    if value is None:
        return None
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def as_number(value: object, name: str) -> float:
    """``value`` as a float; anything but a real number (None, a string, a list, a bool) is refused.

    ``float()`` alone would accept ``"1.5"`` and ``True`` and, for other input, raise an error that
    does not say which argument was wrong.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    return float(value)


def check_positive(value: object, name: str, maximum: float | None = None) -> float:
    """A finite, strictly positive float, at most ``maximum`` when given (a documented bound)."""
    number = as_number(value, name)
    if not np.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {short_repr(value)}")
    if maximum is not None and number > maximum:
        raise ValueError(f"{name} must be a number in (0, {maximum:g}], got {short_repr(value)}")
    return number


def check_within(value: object, name: str, lowest: float, highest: float) -> float:
    """A number in ``[lowest, highest]`` (NaN and inf refused with any finite bounds)."""
    number = as_number(value, name)
    if not lowest <= number <= highest:
        raise ValueError(f"{name} must be a number in [{lowest:g}, {highest:g}], got {short_repr(value)}")
    return number


def check_non_negative(value: object, name: str) -> float:
    """A finite float ≥ 0."""
    number = as_number(value, name)
    if not np.isfinite(number) or number < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def check_fraction(value: object, name: str) -> float:
    """A float in [0, 1]."""
    number = as_number(value, name)
    if not 0.0 <= number <= 1.0:  # NaN fails too
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    return number


def check_seed(value: object, name: str = "seed") -> int | None:
    """None or an integer ≥ 0, what ``numpy.random.default_rng`` accepts as a reproducible seed."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be None or an integer >= 0, got {type(value).__name__} {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {value!r}")
    return int(value)


class NotAnIntegerError(TypeError, ValueError):
    """A count that is not an integer (``2.5``, ``"3"``, ``True``): a ``TypeError`` by Python's convention
    for a wrong type, and a ``ValueError`` for the callers that treat every bad argument as one."""


def check_count(value: object, name: str, minimum: int = 0, maximum: int | None = None) -> int:
    """An integer in ``[minimum, maximum]``: the one integer check of the core, the envs and the trainer.

    A float such as 2.5 or even 2.0 is refused (counts are not rounded), and so is a bool (``True`` is
    not a count): both raise :class:`NotAnIntegerError`. Out of range is a ``ValueError``. ``maximum`` is
    one of the documented bounds of :mod:`dreps_gym.limits`.
    """
    bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum:,}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise NotAnIntegerError(
            f"{name} must be an integer {bound}, got {type(value).__name__} {short_repr(value)}"
        )
    if value < minimum or (maximum is not None and value > maximum):
        raise ValueError(f"{name} must be an integer {bound}, got {short_repr(value)}")
    return int(value)


def short_repr(value: object) -> str:
    """``repr(value)`` cut to 60 characters: a 100,000-digit integer must not fill the message."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103)} digits"
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."
