"""COCO's ``bbob`` suite as problems of the fixed-target harness, through COCO's own package.

Each job is one (strategy, function, dimension, instance): the instance plays the role of the seed (as in
COCO, every instance is run once) and also seeds the strategy. The samples a strategy asks for are
evaluated on a COCO problem observed by COCO's ``Observer``, which writes its standard data folder
``OUT/exdata/<strategy>/fFF_dDD_iII/`` (``.info``, ``.dat``, ``.tdat``, ...); ``cocopp`` reads
``OUT/exdata/<strategy>`` (it searches sub-folders), e.g. ``python -m cocopp OUT/exdata/dreps-N20
OUT/exdata/cmaes-default``. COCO charges every evaluation it sees and measures the best sample so far.

The policy mean is evaluated on an *unobserved* twin of the same problem, so it is not charged (the
harness's rule for every problem) and COCO's data stay the standard best-sample ones; the harness's own
tables rank on the mean.

Conventions (COCO's example experiments): start at ``problem.initial_solution`` (the origin of the
[-5, 5]^D box) with σ0 = 2 in every coordinate (``init_std`` overrides it); budget in evaluations × D;
a run ends at the budget, when the strategy stops, or once every target is reached. f* is taken from
COCO's ``_best_parameter``. Targets: Δf = 10^1 … 10^-8 (ten of COCO's 51 targets, one per decade), plus
the harness's precision targets (5 %, 1 %, 0.1 %, 0.01 % of f(x0) − f*).

``suite: bbob-largescale`` (in a config's ``bbob`` section) runs COCO's large-scale suite instead: the
same 24 functions at D = 20, 40, 80, 160, 320, 640, with their rotations replaced by permuted block
rotations (blocks of up to 40) so that a function costs O(D) to evaluate. Its problems are named
``bbobls_fFF_dDDD`` and grouped as ``largescale <group> D=<D>``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from trainers.experiments.bench.problems import PRECISIONS, Problem, Target, precision_targets

#: The five BBOB function groups.
FUNCTION_GROUPS: dict[str, range] = {
    "separable": range(1, 6),
    "moderate": range(6, 10),
    "ill-conditioned": range(10, 15),
    "multimodal": range(15, 20),
    "weakly structured": range(20, 25),
}
#: Δf targets, one per decade of COCO's 10^2 … 10^-8 range.
DELTA_TARGETS = tuple(10.0**k for k in range(1, -9, -1))
#: COCO practice for the [-5, 5]^D box.
SIGMA0 = 2.0
INSTALL_HINT = "the BBOB benchmark needs COCO: pip install 'dreps-gym[coco]' (coco-experiment, cocopp)"


def function_group(function: int) -> str:
    for name, members in FUNCTION_GROUPS.items():
        if function in members:
            return name
    raise ValueError(f"bbob function must be in 1..24, got {function!r}")


#: The dimensions each COCO suite has.
SUITE_DIMENSIONS: dict[str, tuple[int, ...]] = {
    "bbob": (2, 3, 5, 10, 20, 40),
    "bbob-largescale": (20, 40, 80, 160, 320, 640),
}


def suite_problems(
    functions: Sequence[int] = tuple(range(1, 25)),
    dimensions: Sequence[int] = (2, 5, 10),
    suite: str = "bbob",
) -> list[dict[str, Any]]:
    """Problem specs of the harness for every (function, dimension) of ``suite``."""
    if suite not in SUITE_DIMENSIONS:
        raise ValueError(f"bbob suite must be one of {sorted(SUITE_DIMENSIONS)}, got {suite!r}")
    specs = []
    for dim in dimensions:
        if int(dim) not in SUITE_DIMENSIONS[suite]:
            allowed = ", ".join(map(str, SUITE_DIMENSIONS[suite]))
            raise ValueError(f"{suite} dimensions are {allowed}; got {dim!r}")
        for function in functions:
            function_group(int(function))
            spec = {"kind": "bbob", "function": int(function), "dim": int(dim)}
            specs.append(spec if suite == "bbob" else {**spec, "suite": suite})
    return specs


def _cocoex() -> Any:
    try:
        import cocoex
    except ImportError as err:
        raise ImportError(INSTALL_HINT) from err
    cocoex.log_level("warning")  # not one INFO line per observed problem
    return cocoex


@contextlib.contextmanager
def _in_directory(path: str | Path) -> Iterator[None]:
    """COCO writes relative to the working directory (``exdata/`` and its best-parameter file)."""
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


def _one_problem(function: int, dim: int, instance: int, suite_name: str = "bbob") -> tuple[Any, Any]:
    cocoex = _cocoex()
    options = f"function_indices:{function} dimensions:{dim} instance_indices:{instance}"
    suite = cocoex.Suite(suite_name, "", options)
    return suite, next(iter(suite))


def optimum_value(problem: Any) -> float:
    """f* of a COCO problem: its value at the optimum ``_best_parameter`` writes (in a scratch folder)."""
    with tempfile.TemporaryDirectory() as scratch, _in_directory(scratch):
        problem._best_parameter("print")
        x_opt = np.atleast_1d(np.loadtxt(Path(scratch) / "._bbob_problem_best_parameter.txt"))
    return float(problem(x_opt))


def bbob_problem(spec: Mapping[str, Any], instance: int, workdir: str | None, algorithm: str) -> Problem:
    """The harness problem for ``spec`` (``function``, ``dim``) and ``instance``, observed for ``algorithm``.

    The working directory is ``workdir`` while the problem is open (COCO writes ``exdata/`` there);
    ``close`` frees the observer, which flushes COCO's files, and restores it.
    """
    function, dim, instance = int(spec["function"]), int(spec["dim"]), int(instance)
    suite_name = str(spec.get("suite", "bbob"))
    if instance < 1:
        raise ValueError(f"bbob instances start at 1, got {instance}")
    function_group(function)
    suite, observed = _one_problem(function, dim, instance, suite_name)
    twin_suite, twin = _one_problem(function, dim, instance, suite_name)
    f_opt = optimum_value(twin)
    previous = os.getcwd()
    os.chdir(workdir or previous)
    large = suite_name == "bbob-largescale"
    prefix, width = ("ls_f", 3) if large else ("f", 2)
    folder = Path("exdata") / algorithm / f"{prefix}{function:02d}_d{dim:0{width}d}_i{instance:02d}"
    shutil.rmtree(folder, ignore_errors=True)  # a rerun replaces the job's stale data
    options = f"result_folder: {folder.relative_to('exdata')} algorithm_name: {algorithm}"
    observer = _cocoex().Observer("bbob", options)
    observed.observe_with(observer)

    def reward(thetas: np.ndarray) -> np.ndarray:
        return -np.array([observed(x) for x in np.asarray(thetas, dtype=np.float64)])

    def mean_reward(thetas: np.ndarray) -> np.ndarray:
        return -np.array([twin(x) for x in np.asarray(thetas, dtype=np.float64)])

    def close() -> None:
        observed.free()  # writes the observer's last lines
        twin.free()
        suite.free()
        twin_suite.free()
        os.chdir(previous)

    x0 = np.asarray(twin.initial_solution, dtype=np.float64)
    initial = -float(twin(x0))
    targets = (
        *(Target(f"Δf 1e{int(np.log10(d)):+d}", -(f_opt + d)) for d in DELTA_TARGETS),
        *precision_targets(initial, -f_opt, spec.get("precisions", PRECISIONS)),
    )
    name = f"bbobls_f{function:02d}_d{dim:03d}" if large else f"bbob_f{function:02d}_d{dim:02d}"
    group = f"{'largescale ' if large else ''}{function_group(function)} D={dim}"
    return Problem(
        name, dim, reward, x0, float(spec.get("init_std", SIGMA0)), tuple(targets), group, mean_reward,
        close,
    )  # fmt: skip
