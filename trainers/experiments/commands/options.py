"""The options, checks and help texts that several commands share, written once.

Standard library only at import time (the parser is built for ``--help`` too); the strategy registry
and the baselines are imported when a help text names them.
"""

from __future__ import annotations

import argparse

CONFIG_HELP = """\
Config schema (YAML):
  name: multimodal2d                          run / folder name (one path component)
  env: {id: dreps_gym/Multimodal2D-v0, kwargs: {}}
  n_rollouts: 100                             rollouts per policy update (N)
  updates: 40                                 total_timesteps = n_rollouts * updates
  init_std: 1.0                               initial policy N(init_mean or 0, init_std^2 I)
  init_mean: 0.0                              optional, a number or a list (one per parameter)
  n_envs: 1                                   optional, >1 shares the rollouts over sub-processes
  seeds: 50                                   seeds of a comparison (train uses --seed)
  threshold: -11.53                           optional success threshold on the policy mean's reward
  plugins: [my_package.strategies]            optional, modules registering more strategies
  evaluation: {n_episodes: 10, every: 200, final_episodes: 100}
                                              optional, step envs: how the policy mean is scored
  strategies: {reps: {epsilon: 0.5}, dreps: {epsilon: 0.5, n_reuse: 400}}
Unknown or invalid keys are rejected with a message naming the key.
"""


def strategy_names() -> str:
    """The registry's strategies and the baselines' agents, as ``--help`` lists them."""
    try:
        from trainers.experiments.baselines import SB3_AGENTS
        from trainers.strategies import STRATEGIES
    except ImportError as err:  # the help still prints; the command will give the install hint
        return f"(unavailable: {err})"
    return f"{', '.join(STRATEGIES)}; SB3 agents: {', '.join(SB3_AGENTS)}"


def strategy_option(parser: argparse.ArgumentParser, text: str) -> None:
    """``--strategy S``, repeatable and case-insensitive; its help lists the names it accepts."""
    parser.add_argument(
        "--strategy",
        action="append",
        metavar="S",
        type=str.lower,
        help=f"{text} (repeatable, case-insensitive; {strategy_names()})",
    )


def allow_plugins_option(parser: argparse.ArgumentParser) -> None:
    """``--allow-plugins``: a config's imports run code, so they wait for the user's word."""
    parser.add_argument(
        "--allow-plugins",
        action="store_true",
        help="let the config import the modules it names (plugins:, an env.id written module:id); a "
        "config that names one is refused without it, since importing a module runs its code",
    )


def at_least(value: int | None, name: str, minimum: int) -> int | None:
    """``value`` if it is unset or at least ``minimum``; otherwise the one-line error naming the option."""
    if value is not None and value < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {value}")
    return value


def canonical(name: str) -> str:
    """A ``--strategy`` value as the registry spells it (the registry is imported only when asked)."""
    from trainers.arguments import canonical_name

    return canonical_name(name)
