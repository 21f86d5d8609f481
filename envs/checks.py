"""Constructor-argument checks shared by the envs: each error names the argument it refuses.

An env with a NaN scale or a goal on its start builds fine and then returns NaN rewards or nonsense
thousands of rollouts later, so every argument is checked once, when the env is made.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np


def real(
    name: str, value: object, low: float = -np.inf, high: float = np.inf, *, strict_low: bool = False
) -> float:
    """``value`` as a finite float in ``[low, high]`` (``(low, high]`` if ``strict_low``).

    A non-number (``'a'``, None, a list) is a ``TypeError``; NaN, inf or out of range a ``ValueError``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    number = float(value)
    too_low = number <= low if strict_low else number < low
    if not np.isfinite(number) or too_low or number > high:
        interval = f"{'(' if strict_low else '['}{low:g}, {high:g}]"
        raise ValueError(f"{name} must be a finite number in {interval}, got {value!r}")
    return number


def flag(name: str, value: object) -> bool:
    """``value`` as a bool (numpy bools accepted); anything else is a ``TypeError``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def choice(name: str, value: object, options: Sequence[str]) -> str:
    """``value`` if it is one of the strings ``options``."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {tuple(options)}, got {value!r}")
    return value


def point(name: str, value: object, size: int) -> tuple[float, ...]:
    """A finite point of ``size`` real coordinates, as a tuple of floats."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be a sequence of {size} numbers, got {value!r}")
    if len(value) != size:
        raise ValueError(f"{name} must have {size} coordinates, got {len(value)}")
    return tuple(real(f"{name}[{k}]", v) for k, v in enumerate(value))
