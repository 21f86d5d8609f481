"""Training any Gymnasium env without a config file: ``train --env ID``, rl-baselines3-zoo style.

A per-env table (``configs/hyperparams/gym.yml``, one entry per Gymnasium id) holds the wrapper's and the
trainer's settings (policy, observation normalisation, episodes per θ, N, ``init_std``, the budget and the
success threshold) and each strategy's own parameters. :func:`zoo_config` turns an id, a strategy, a budget
and ``--params key:value`` overrides into a validated config of :mod:`trainers.experiments.config`, so
``train --env`` runs exactly the job, logs and files that ``train CONFIG`` does.

An id that is not in the table gets :func:`fallback_row`, a rule that reads the env's spaces:

* the linear policy on normalised observations (ARS V2), one episode per θ;
* ``N = max(10, 4 + ⌊3 ln D⌋)`` θ per update (CMA-ES' population rule; D = a·(o + 1) parameters);
  DREPS and nDREPS keep their own reuse (4N), REPS gets ``n_reuse = 4N`` too (its default is the paper's);
* ``init_std = 0.5 · h / (√(o + 1) · max(1, s))``: ``h`` is the median half-width of the action box, so with
  unit-scale inputs the initial actions spread over about half the action range; ``s`` is the root mean
  square of the raw observations over a probe episode of random actions: the first batch sees raw
  observations (the normaliser has no statistics yet), and a large raw scale would saturate every
  action of it;
* a budget of 100 updates and the spec's ``reward_threshold``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from trainers.experiments.config import ConfigError, validate_config

#: The checked-in table (``--hyperparams`` reads another).
HYPERPARAMS = Path(__file__).resolve().parents[2] / "configs" / "hyperparams" / "gym.yml"
#: Keys of a row that configure the episodic wrapper (``gym.make("dreps_gym/Episodic-v0", ...)``).
WRAPPER_KEYS = (
    "policy", "normalize_observations", "n_episodes", "n_basis", "max_episode_steps", "param_bound",
    "common_random_numbers",
)  # fmt: skip
#: Keys of a row that configure the trainer and the run.
RUN_KEYS = ("n_rollouts", "init_std", "episodes", "threshold", "evaluation")
#: Strategy sections a row may have (strategies and the ARS baseline).
SECTIONS = ("dreps", "ndreps", "reps", "cmaes", "lra-cma", "sep-cma", "random", "ars")
_PROBE_STEPS = 200


def load_table(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The per-env table: id -> row, each row's keys checked."""
    import yaml

    path = Path(path or HYPERPARAMS)
    if not path.is_file():
        raise ConfigError(f"hyperparameter table not found: {path} (pass --hyperparams FILE)")
    table = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path}: must map Gymnasium ids to rows")
    for env_id, row in table.items():
        if not isinstance(row, Mapping):
            raise ConfigError(f"{path}: {env_id}: a row must be a mapping, got {row!r}")
        _check_keys(row, f"{path}: {env_id}")
    return {str(env_id): dict(row) for env_id, row in table.items()}


def _check_keys(row: Mapping[str, Any], where: str) -> None:
    allowed = (*WRAPPER_KEYS, *RUN_KEYS, *SECTIONS)
    for key, value in row.items():
        if key not in allowed:
            raise ConfigError(f"{where}: {key}: unknown key (allowed: {', '.join(allowed)})")
        if key in SECTIONS and not isinstance(value, Mapping | None):
            raise ConfigError(f"{where}: {key}: a strategy's section must be a mapping, got {value!r}")


def parse_params(items: Sequence[str] | None) -> dict[str, Any]:
    """``["init_std:0.3", "n_reuse:40"]`` -> ``{"init_std": 0.3, "n_reuse": 40}`` (values read as YAML)."""
    import yaml

    params: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = str(item).partition(":")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"--params: expected key:value, got {item!r}")
        try:
            params[key] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f"--params: {key}: cannot read value {text!r} ({err})") from None
    return params


def zoo_config(
    env_id: str,
    strategy: str,
    episodes: int | None = None,
    params: Mapping[str, Any] | None = None,
    table_path: str | Path | None = None,
) -> tuple[dict[str, Any], str]:
    """A validated config training ``strategy`` on ``env_id``, and where its defaults came from.

    :returns: ``(config, source)`` with ``source`` ``"table"`` or ``"fallback rule"``. The config's
        ``total_timesteps`` is the budget in episodes (``episodes``, else the row's).
    """
    check_step_env(env_id)
    table = load_table(table_path)
    row, source = (table[env_id], "table") if env_id in table else (fallback_row(env_id), "fallback rule")
    merged = {k: v for k, v in row.items() if k not in SECTIONS}
    merged.update(dict(row.get(strategy) or {}))
    merged.update(dict(params or {}))
    budget = episodes if episodes is not None else merged.pop("episodes", None)
    merged.pop("episodes", None)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"episodes: must be a positive integer, got {budget!r}")
    wrapper = {k: merged.pop(k) for k in WRAPPER_KEYS if k in merged}
    n_rollouts = merged.pop("n_rollouts", 10)
    raw = {
        "name": re.sub(r"[^A-Za-z0-9_.-]", "_", env_id),
        "description": f"{env_id} from the {source}",
        "env": {"id": "dreps_gym/Episodic-v0", "kwargs": {"env_id": env_id, **wrapper}},
        "n_rollouts": n_rollouts,
        "updates": max(1, math.ceil(budget / n_rollouts)) if isinstance(n_rollouts, int) else 1,
        "init_std": merged.pop("init_std", 1.0),
        "threshold": merged.pop("threshold", None),
        "evaluation": merged.pop("evaluation", None),
        "strategies": {strategy: merged},
    }
    config = validate_config(raw)
    config["total_timesteps"] = budget
    return config, source


def check_step_env(env_id: str) -> None:
    """A registered step-based Gymnasium id (not one of the project's episodic tasks)."""
    import gymnasium as gym

    import dreps_gym  # noqa: F401  (registers our ids)

    if env_id not in gym.registry:
        near = [k for k in gym.registry if k.split("/")[-1].lower() == env_id.split("/")[-1].lower()]
        near = near or [k for k in gym.registry if k.lower().startswith(env_id.split("-")[0].lower())][:3]
        hint = f"; did you mean {', '.join(map(repr, near))}?" if near else ""
        raise ValueError(f"--env: {env_id!r} is not a registered Gymnasium id{hint}")
    if env_id.startswith("dreps_gym/"):
        raise ValueError(
            f"--env: {env_id} is already a parameter-space task: train it from its config, e.g. "
            "python -m dreps_gym train configs/multimodal2d.yaml"
        )


def fallback_row(env_id: str, seed: int = 0) -> dict[str, Any]:
    """Defaults for an env the table lacks, from its action bounds and observation scale (module doc)."""
    import gymnasium as gym
    from gymnasium import spaces

    from dreps_gym.extras import MissingExtraError
    from envs.wrappers import dependency_hint

    try:
        env = gym.make(env_id)
    except gym.error.DependencyNotInstalled as err:
        raise MissingExtraError(f"--env {env_id}: {err}; {dependency_hint(env_id)}") from err
    try:
        act, obs_space = env.action_space, env.observation_space
        flat = isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1
        if not isinstance(act, spaces.Box) or not flat:
            raise ValueError(
                f"--env: {env_id} needs a Box action space and a flat Box observation, got {act} and "
                f"{obs_space}"
            )
        obs_scale = probe_observation_scale(env, seed)
        if env.spec is None or env.spec.max_episode_steps is None:
            raise ValueError(f"--env: {env_id} has no time limit; set max_episode_steps with --params")
        threshold = env.spec.reward_threshold
    finally:
        env.close()
    n_obs, n_act = int(obs_space.shape[0]), int(np.prod(act.shape))
    half = float(np.median((np.asarray(act.high, float) - np.asarray(act.low, float)) / 2))
    if not math.isfinite(half) or half <= 0:
        raise ValueError(f"--env: {env_id}'s action bounds must be finite, got {act}")
    dim = n_act * (n_obs + 1)
    n_rollouts = max(10, 4 + int(3 * math.log(dim)))
    init_std = 0.5 * half / (math.sqrt(n_obs + 1) * max(1.0, obs_scale))
    return {
        "policy": "linear",
        "normalize_observations": True,
        "n_episodes": 1,
        "n_rollouts": n_rollouts,
        "init_std": float(f"{init_std:.3g}"),
        "episodes": 100 * n_rollouts,
        "threshold": None if threshold is None else float(threshold),
        "reps": {"n_reuse": 4 * n_rollouts},
    }


def probe_observation_scale(env: Any, seed: int, steps: int = _PROBE_STEPS) -> float:
    """Root mean square of the raw observations over up to ``steps`` random actions from a seeded reset."""
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    seen = [np.asarray(obs, dtype=np.float64)]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        seen.append(np.asarray(obs, dtype=np.float64))
        if terminated or truncated:
            break
    values = np.stack(seen)
    scale = float(np.sqrt(np.mean(values[np.isfinite(values)] ** 2)))
    return scale if math.isfinite(scale) else 1.0


def describe(config: Mapping[str, Any], strategy: str, source: str) -> str:
    """One line saying what ``train --env`` runs, and from where its defaults came."""
    kwargs = dict(config["env"]["kwargs"])
    env_id = kwargs.pop("env_id")
    params = config["strategies"][strategy]
    return (
        f"{env_id} ({source}): {kwargs}, N = {config['n_rollouts']}, init_std {config['init_std']}, "
        f"{config['total_timesteps']} episodes, threshold {config['threshold']}, {strategy} {params}"
    )
