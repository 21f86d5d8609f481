"""Timing helpers shared by the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def call_times(function: Callable[[], object], repeats: int) -> list[float]:
    """Wall times (s) of ``repeats`` calls, after one untimed warm-up call."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def best_time(function: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls (seconds): the least disturbed by other processes."""
    return min(call_times(function, repeats))


def median_time(function: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls (seconds)."""
    return float(np.median(call_times(function, repeats)))
