"""Configs are untrusted data too: a hostile YAML file is one line on stderr and exit 2, quickly.

Each case runs ``python -m dreps_gym validate`` in a subprocess with a timeout, so that a regression (a
pycma option that never returns, an alias bomb that expands to 10⁹ values) fails instead of hanging.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dreps_gym  # noqa: F401  (registers the ids)
from dreps_gym.limits import MAX_DIM, MAX_OPTIMA, MAX_POPULATION
from trainers import EpisodicTrainer
from trainers.strategies import make_strategy

ROOT = Path(__file__).resolve().parents[1]
HEAD = "name: t\nenv: {id: dreps_gym/Multimodal2D-v0}\nupdates: 2\n"
#: Generous (the process start and imports are most of it; the refusals themselves take milliseconds).
SECONDS = 30.0


def _alias_bomb() -> str:
    """3 KB that expand through aliases to 10⁹ values of ``nu_min``."""
    lines = [HEAD.rstrip(), "n_rollouts: 10", "a0: &a0 [" + ", ".join(["1.0"] * 10) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    return "\n".join([*lines, "strategies: {dreps: {nu_min: *a8}}", ""])


CASES = {
    "cma_option_eval_string": (
        HEAD + "n_rollouts: 10\nstrategies: {cmaes: {cma_options: {tolx: '9**9**8'}}}\n",
        r"strategies\.cmaes\.cma_options.*cma_options\.tolx: .*pycma evaluates strings",
    ),
    "alias_bomb": (
        _alias_bomb(),
        r"strategies\.dreps\.nu_min: the config expands to more than 100,000 values",
    ),
    "n_rollouts_past_the_bound": (
        HEAD + "n_rollouts: 99999999999999999999999\nstrategies: {reps: {}}\n",
        r"n_rollouts: must be an integer in \[1, 100,000\]",
    ),
    "env_dim_past_the_bound": (
        HEAD.replace(
            "{id: dreps_gym/Multimodal2D-v0}", "{id: dreps_gym/Multimodal2D-v0, kwargs: {dim: 1000000000}}"
        )
        + "n_rollouts: 10\nstrategies: {reps: {}}\n",
        r"env\.kwargs: dim must be an integer in \[2, 10,000\]",
    ),
    "n_optima_past_the_bound": (
        HEAD.replace(
            "{id: dreps_gym/Multimodal2D-v0}",
            "{id: dreps_gym/Multimodal2D-v0, kwargs: {n_optima: 1000000000}}",
        )
        + "n_rollouts: 10\nstrategies: {reps: {}}\n",
        r"env\.kwargs: n_optima must be an integer in \[1, 1,000\]",
    ),
    "5000_digit_integer": (
        HEAD + "n_rollouts: 10\nseeds: " + "9" * 5000 + "\nstrategies: {reps: {}}\n",
        r"line 5",
    ),
    "nested_5000_deep": ("name: t\nenv: " + "[" * 5000 + "]" * 5000 + "\n", r"nested too deeply"),
    "popsize_past_the_bound": (
        HEAD + "n_rollouts: 10\nstrategies: {cmaes: {popsize: 1000000000}}\n",
        r"strategies\.cmaes\.popsize: .*popsize must be an integer in \[2, 100,000\]",
    ),
    "file_over_1_MiB": (HEAD + "description: '" + "x" * (1 << 20) + "'\n", r"bytes; a config holds at most"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_hostile_config_is_one_line_and_exit_2(case: str, tmp_path: Path) -> None:
    text, message = CASES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "dreps_gym", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=tmp_path,
    )
    elapsed = time.perf_counter() - start
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-2000:]
    assert lines[0].startswith(f"dreps-gym: error: {path}") and re.search(message, lines[0]), lines[0]
    assert elapsed < SECONDS


def test_documented_bounds_are_refused_at_construction_fast() -> None:
    """``gym.make(..., n_optima=10**9)`` never returned before; now it is refused before allocating."""
    start = time.perf_counter()
    with pytest.raises(ValueError, match=rf"n_optima must be an integer in \[1, {MAX_OPTIMA:,}\]"):
        gym.make("dreps_gym/Multimodal2D-v0", n_optima=10**9)
    with pytest.raises(ValueError, match=rf"dim must be an integer in \[2, {MAX_DIM:,}\]"):
        gym.make("dreps_gym/Multimodal2D-v0", dim=MAX_DIM + 1)
    assert time.perf_counter() - start < 5.0
    with pytest.raises(ValueError, match=r"n_rollouts must be an integer in \[1, 100,000\]"):
        EpisodicTrainer("dreps_gym/Multimodal2D-v0", n_rollouts=MAX_POPULATION + 1)
    with pytest.raises(ValueError, match=r"env_kwargs: dim must be an integer in \[2, 10,000\]"):
        EpisodicTrainer("dreps_gym/Multimodal2D-v0", env_kwargs={"dim": 10**9})
    strategy = make_strategy("reps", np.zeros(2), np.eye(2), seed=0)
    with pytest.raises(ValueError, match=r"n must be an integer in \[1, 100,000\]"):
        strategy.ask(10**9)
    with pytest.raises(ValueError, match=r"n_reuse must be an integer in \[0, 100,000\]"):
        make_strategy("reps", np.zeros(2), np.eye(2), n_reuse=10**12)
    with pytest.raises(ValueError, match=r"restarts must be an integer in \[0, 1,000\]"):
        make_strategy("dreps", np.zeros(2), np.eye(2), restarts=10**9)
