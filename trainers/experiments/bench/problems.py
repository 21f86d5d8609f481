"""The problems of the fixed-target harness: batched reward functions with targets.

A :class:`Problem` is a batched reward function (rewards are maximised), its initial distribution and its
:class:`Target` levels. **Targets**: a run reaches one at the first update where the reward of its policy
mean is ≥ the level. Precision targets (default 5 %, 1 %, 0.1 %, 0.01 %) sit that fraction of the range
``f* − f(initial mean)`` below the optimum f*; problems whose optimum is unknown bring their own levels
(bottles: success; circle: cost fractions of the demonstration's). COCO's BBOB problems are in
:mod:`trainers.experiments.bench.bbob`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

#: Default precision targets: fractions of the range between the initial mean's reward and the optimum.
PRECISIONS = (0.05, 0.01, 0.001, 0.0001)


@dataclass(frozen=True)
class Target:
    """A reward level to reach (≥), with its label in tables (``"1%"``, ``"1e-08"``, ``"success"``)."""

    label: str
    level: float


@dataclass
class Problem:
    """A batched reward function with an initial distribution and its targets.

    ``mean_reward`` evaluates the policy mean without charging it (BBOB: an unobserved twin of the
    observed COCO problem); by default it is ``reward``. ``close`` releases resources (COCO's observer).
    """

    name: str
    dim: int
    reward: Callable[[np.ndarray], np.ndarray]
    init_mean: np.ndarray
    init_std: float
    targets: tuple[Target, ...]
    group: str = ""
    mean_reward: Callable[[np.ndarray], np.ndarray] | None = None
    close: Callable[[], None] | None = None

    def evaluate_mean(self, mean: np.ndarray) -> float:
        return float((self.mean_reward or self.reward)(mean[None])[0])


def precision_targets(
    initial: float, optimum: float, precisions: Sequence[float] = PRECISIONS
) -> tuple[Target, ...]:
    """Levels ``f* − p (f* − f0)`` for each precision p (labels like ``"1%"``, ``"0.01%"``)."""
    if not (math.isfinite(initial) and math.isfinite(optimum)) or optimum <= initial:
        raise ValueError(f"the optimum {optimum} must be finite and above the initial reward {initial}")
    for p in precisions:
        if not 0.0 < float(p) < 1.0:
            raise ValueError(f"precisions must be in (0, 1), got {p!r}")
    return tuple(Target(f"{100 * p:g}%", optimum - p * (optimum - initial)) for p in precisions)


def _multimodal_problem(spec: Mapping[str, Any]) -> Problem:
    from envs.multimodal import default_optima, multimodal_reward

    dim, n_optima = int(spec.get("dim", 2)), int(spec.get("n_optima", 3))
    optima = default_optima(dim, n_optima=n_optima)

    def reward(thetas: np.ndarray) -> np.ndarray:
        return multimodal_reward(thetas, optima)

    return _with_precisions(f"multimodal_d{dim}_k{n_optima}", dim, reward, ray_maximum(reward, optima), spec)


def ray_maximum(reward: Callable[[np.ndarray], np.ndarray], optima: np.ndarray) -> float:
    """The maximum of eq. (12) for a symmetric set of optima (any ψ_i maps onto any other).

    With K ≥ 5 the maxima move inward from the ψ_i. The symmetries that fix ψ_0 fix its (unique nearby)
    maximum too, so it lies on the ray from the optima's mean ψ̄ through ψ_0: a 1-D search.
    """
    from scipy.optimize import minimize_scalar

    centre, direction = optima.mean(axis=0), optima[0] - optima.mean(axis=0)

    def along(t: float) -> float:
        return -float(reward((centre + t * direction)[None])[0])

    result = minimize_scalar(along, bounds=(0.0, 1.5), method="bounded", options={"xatol": 1e-12})
    return max(-float(result.fun), -along(1.0))


def _function_problem(spec: Mapping[str, Any]) -> Problem:
    from envs.functions import make_function

    dim = int(spec.get("dim", 2))
    kwargs = dict(spec.get("kwargs", {}))
    function = make_function(str(spec["function"]), dim, **kwargs)
    return _with_precisions(f"{function.name}_d{dim}", dim, function, function.optimum_reward, spec)


def _with_precisions(
    name: str, dim: int, reward: Callable[[np.ndarray], np.ndarray], optimum: float, spec: Mapping[str, Any]
) -> Problem:
    mean = np.broadcast_to(np.asarray(spec.get("init_mean", 0.0), dtype=np.float64), (dim,)).copy()
    initial = float(reward(mean[None])[0])
    targets = precision_targets(initial, optimum, spec.get("precisions", PRECISIONS))
    return Problem(
        str(spec.get("name", name)), dim, reward, mean, float(spec.get("init_std", 1.0)), targets,
        str(spec.get("group", "")),
    )  # fmt: skip


def _env_problem(spec: Mapping[str, Any]) -> Problem:
    """Bottles (kinematic backend) or circle through the env's ``evaluate_batch``."""
    kind = spec["kind"]
    if kind == "bottles":
        from envs.wam.bottles import WamBottlesEnv

        kwargs = {
            "backend": "kinematic",
            "layout": {"bottle_fractions": [0.42, 0.58]},
            **spec.get("kwargs", {}),
        }
        env: Any = WamBottlesEnv(**kwargs)
    else:
        from envs.wam.circle import WamCircleEnv

        env = WamCircleEnv(**spec.get("kwargs", {}))
    dim = int(env.action_space.shape[0])

    def reward(thetas: np.ndarray) -> np.ndarray:
        return np.asarray(env.evaluate_batch(thetas)[0], dtype=np.float64)

    mean = np.zeros(dim)
    initial = float(reward(mean[None])[0])
    targets = _bottle_targets(initial) if kind == "bottles" else _circle_targets(initial, spec)
    return Problem(
        str(spec.get("name", kind)), dim, reward, mean, float(spec.get("init_std", 1.0)), targets,
        str(spec.get("group", "")),
    )  # fmt: skip


#: The bottle task's reward cannot exceed −0.15 × 0.7 m (the straight line's length, which knocks both
#: bottles), so precisions are measured against that bound; "success" is eq. (14)'s R > −1.
BOTTLES_BOUND = -0.105
#: Circle cost targets: fractions of the demonstration's cost (θ = 0). 30 REPS updates of 50 reach ≈ 0.47.
CIRCLE_FRACTIONS = (0.75, 0.6, 0.5, 0.48)


def _bottle_targets(initial: float) -> tuple[Target, ...]:
    success = Target("success", float(np.nextafter(-1.0, 0.0)))
    return (success, *precision_targets(initial, BOTTLES_BOUND, PRECISIONS[:3]))


def _circle_targets(initial: float, spec: Mapping[str, Any]) -> tuple[Target, ...]:
    fractions = spec.get("cost_fractions", CIRCLE_FRACTIONS)
    return tuple(Target(f"cost {f:g}×demo", initial * float(f)) for f in fractions)


PROBLEM_KINDS: dict[str, Callable[[Mapping[str, Any]], Problem]] = {
    "multimodal": _multimodal_problem,
    "function": _function_problem,
    "bottles": _env_problem,
    "circle": _env_problem,
}


def local_problem(spec: Mapping[str, Any]) -> Problem:
    """The problem of a non-BBOB spec (``{"kind": "multimodal", "dim": 5, "n_optima": 3}``, ...), built
    once per process (the WAM envs take a second to make)."""
    kind = spec.get("kind")
    if kind not in PROBLEM_KINDS:
        raise ValueError(f"problem kind must be one of {[*PROBLEM_KINDS, 'bbob']}, got {kind!r}")
    return _cached_problem(json.dumps(dict(spec), sort_keys=True))


@lru_cache(maxsize=64)
def _cached_problem(key: str) -> Problem:
    spec = json.loads(key)
    return PROBLEM_KINDS[spec["kind"]](spec)


def problem_name(spec: Mapping[str, Any]) -> str:
    """The name a spec's problem will carry (without building it)."""
    if "name" in spec:
        return str(spec["name"])
    kind, dim = spec.get("kind"), spec.get("dim", 2)
    if kind == "multimodal":
        return f"multimodal_d{dim}_k{spec.get('n_optima', 3)}"
    if kind == "function":
        name = spec["function"]
        if name == "mixture":
            name = f"mixture{int(spec.get('kwargs', {}).get('n_local', 4)) + 1}"
        return f"{name}_d{dim}"
    if kind == "bbob":
        if spec.get("suite") == "bbob-largescale":
            return f"bbobls_f{int(spec['function']):02d}_d{int(dim):03d}"
        return f"bbob_f{int(spec['function']):02d}_d{int(dim):02d}"
    return str(kind)
