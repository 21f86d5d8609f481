"""The Gymnasium results table's statistics (``benchmarks/bench_zoo.py``): quartiles of "episodes to the
threshold" where some runs never reach it."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_zoo.py"


@pytest.fixture(scope="module")
def bench_zoo() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_zoo", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_median_on_a_run_that_reached_is_that_run(bench_zoo: ModuleType) -> None:
    assert bench_zoo.quartiles([1960.0, 2000.0, math.inf]) == (1980.0, 2000.0, math.inf)


def test_quartiles_among_runs_that_never_reached_are_infinite(bench_zoo: ModuleType) -> None:
    assert bench_zoo.quartiles([100.0, math.inf, math.inf]) == (math.inf, math.inf, math.inf)
    assert bench_zoo.quartiles([math.inf] * 3) == (math.inf, math.inf, math.inf)
    assert bench_zoo.quartiles([5.0, 6.0, 7.0]) == (5.5, 6.0, 6.5)
