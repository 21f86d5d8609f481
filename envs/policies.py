"""Parameterised policies that turn a parameter vector θ into a controller for a step-based env.

Parameter-space search needs a fixed map from θ to behaviour. Each policy here is split in two calls so
that the per-step cost stays small: :meth:`Policy.start` parses θ once per episode (reshapes the linear
gains, integrates the whole open-loop trajectory), :meth:`Policy.act` maps one observation to one action.

Parameter counts (``obs_dim`` = observation length, ``act_dim`` = action length):

=====================  ==============================  ===========================================
policy                 n_params                        action
=====================  ==============================  ===========================================
``linear``             ``act_dim * (obs_dim + 1)``     ``clip(W · normalise(obs) + b)``, θ = (W, b)
``rbf`` (in time)      ``act_dim * n_basis``           ``clip(Φ(t) · w)``, Gaussians over the steps
``dmp``                ``act_dim * (n_basis + 1)``     ``clip(y(t))``, DMP from 0 to goal g, θ = (w, g)
callable               given by the user               ``clip(fn(θ, obs))``
=====================  ==============================  ===========================================

Only ``linear`` reads observations (and therefore the running normaliser); the time-based ones are
open-loop trajectories, the right parameterisation for tasks whose solution is one movement.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np


class Policy:
    """θ -> controller. Subclasses set :attr:`n_params` and implement :meth:`start` and :meth:`act`."""

    #: The policy reads the observation through the running normaliser (ARS' state normalisation).
    uses_observations: bool = False
    n_params: int

    def __init__(self, action_low: np.ndarray, action_high: np.ndarray) -> None:
        self.low = np.asarray(action_low, dtype=np.float64)
        self.high = np.asarray(action_high, dtype=np.float64)
        if not (np.all(np.isfinite(self.low)) and np.all(np.isfinite(self.high))):
            raise ValueError("the env's action space must have finite bounds to clip actions to")
        self.act_dim = int(self.low.size)

    def start(self, theta: np.ndarray) -> Any:
        """Per-episode state built from θ (whatever :meth:`act` needs)."""
        raise NotImplementedError

    def act(self, state: Any, obs: np.ndarray, t: int) -> np.ndarray:
        """The action at step ``t`` given the (normalised, for ``linear``) observation."""
        raise NotImplementedError

    def clip(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self.low, self.high)


class LinearPolicy(Policy):
    """``action = clip(W z + b)`` with ``z`` the normalised observation: the ARS paper's linear policy."""

    uses_observations = True

    def __init__(self, obs_dim: int, action_low: np.ndarray, action_high: np.ndarray) -> None:
        super().__init__(action_low, action_high)
        self.obs_dim = int(obs_dim)
        self.n_params = self.act_dim * (self.obs_dim + 1)

    def start(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        split = self.act_dim * self.obs_dim
        return theta[:split].reshape(self.act_dim, self.obs_dim), theta[split:]

    def act(self, state: tuple[np.ndarray, np.ndarray], obs: np.ndarray, t: int) -> np.ndarray:
        gains, bias = state
        return self.clip(gains @ obs + bias)


class _TrajectoryPolicy(Policy):
    """Open-loop: :meth:`trajectory` gives all actions of an episode; steps past the horizon hold the last."""

    def __init__(self, action_low: np.ndarray, action_high: np.ndarray, horizon: int) -> None:
        super().__init__(action_low, action_high)
        if int(horizon) < 2:
            raise ValueError(f"horizon must be an integer >= 2 (the episode's steps), got {horizon!r}")
        self.horizon = int(horizon)

    def trajectory(self, theta: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def start(self, theta: np.ndarray) -> np.ndarray:
        return self.clip(self.trajectory(theta))

    def act(self, state: np.ndarray, obs: np.ndarray, t: int) -> np.ndarray:
        return state[min(t, self.horizon - 1)]


class RBFTimePolicy(_TrajectoryPolicy):
    """Per action dimension, a weighted sum of ``n_basis`` normalised Gaussians over the episode's steps.

    Centres are equally spaced over ``[0, horizon - 1]`` with a standard deviation of half the spacing:
    neighbours overlap enough for a smooth trajectory, and each weight mostly moves its own stretch of
    time (a wider basis would blur every weight over the whole episode).
    """

    def __init__(self, action_low: np.ndarray, action_high: np.ndarray, horizon: int, n_basis: int) -> None:
        super().__init__(action_low, action_high, horizon)
        if int(n_basis) < 2:
            raise ValueError(f"n_basis must be an integer >= 2, got {n_basis!r}")
        self.n_basis = int(n_basis)
        self.n_params = self.act_dim * self.n_basis
        steps = np.arange(self.horizon, dtype=np.float64)[:, None]
        centers = np.linspace(0.0, self.horizon - 1, self.n_basis)
        width = 0.5 * (centers[1] - centers[0])
        activations = np.exp(-0.5 * ((steps - centers) / width) ** 2)
        self.features = activations / activations.sum(axis=1, keepdims=True)  # (horizon, n_basis)

    def trajectory(self, theta: np.ndarray) -> np.ndarray:
        return self.features @ theta.reshape(self.act_dim, self.n_basis).T


class DMPPolicy(_TrajectoryPolicy):
    """The project's DMP (:mod:`envs.dmp`) from 0 to a learnt goal, one DoF per action dimension.

    Weights are scaled by the DMP's stiffness ``α_z β_z`` so that θ of order 1 bends the path by order 1
    (unscaled forcing weights would need values in the hundreds).
    """

    def __init__(self, action_low: np.ndarray, action_high: np.ndarray, horizon: int, n_basis: int) -> None:
        from envs.dmp import DMP

        super().__init__(action_low, action_high, horizon)
        if int(n_basis) < 2:
            raise ValueError(f"n_basis must be an integer >= 2, got {n_basis!r}")
        self.n_basis = int(n_basis)
        self.n_params = self.act_dim * (self.n_basis + 1)
        # execution time 1 on a grid of horizon - 1 intervals: one DMP sample per env step
        self.dmp = DMP(
            self.act_dim, self.n_basis, execution_time=1.0, dt=1.0 / (self.horizon - 1), substeps=2
        )
        self.weight_scale = self.dmp.alpha_z * self.dmp.beta_z

    def trajectory(self, theta: np.ndarray) -> np.ndarray:
        split = self.act_dim * self.n_basis
        weights = self.weight_scale * theta[:split].reshape(self.act_dim, self.n_basis)
        goal = theta[split:]
        return self.dmp.positions(weights, np.zeros(self.act_dim), goal)[0, : self.horizon]


class CallablePolicy(Policy):
    """A user function ``fn(theta, obs) -> action`` with a stated parameter count (sees the raw obs)."""

    def __init__(
        self,
        fn: Callable[[np.ndarray, np.ndarray], Any],
        n_params: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
    ) -> None:
        super().__init__(action_low, action_high)
        if isinstance(n_params, bool) or not isinstance(n_params, int) or n_params < 1:
            raise ValueError(f"n_params must be a positive integer for a callable policy, got {n_params!r}")
        self.fn, self.n_params = fn, n_params

    def start(self, theta: np.ndarray) -> np.ndarray:
        return theta

    def act(self, state: np.ndarray, obs: np.ndarray, t: int) -> np.ndarray:
        action = np.asarray(self.fn(state, obs), dtype=np.float64).reshape(-1)
        if action.shape != (self.act_dim,) or not np.all(np.isfinite(action)):
            raise ValueError(
                f"the policy callable must return {self.act_dim} finite numbers, got {np.shape(action)}"
            )
        return self.clip(action)


def make_policy(
    policy: str | Callable[[np.ndarray, np.ndarray], Any],
    obs_dim: int,
    action_low: np.ndarray,
    action_high: np.ndarray,
    horizon: int,
    n_basis: int = 10,
    n_params: int | None = None,
) -> Policy:
    """Build a policy by name (``linear``, ``rbf``, ``dmp``) or from a callable ``fn(θ, obs)``."""
    if callable(policy):
        if n_params is None:
            raise ValueError("a callable policy needs n_params (the length of θ)")
        return CallablePolicy(policy, n_params, action_low, action_high)
    if n_params is not None:
        raise ValueError("n_params is only for callable policies; the named ones have fixed counts")
    if policy == "linear":
        return LinearPolicy(obs_dim, action_low, action_high)
    if policy == "rbf":
        return RBFTimePolicy(action_low, action_high, horizon, n_basis)
    if policy == "dmp":
        return DMPPolicy(action_low, action_high, horizon, n_basis)
    raise ValueError(f"policy must be 'linear', 'rbf', 'dmp' or a callable fn(theta, obs), got {policy!r}")


def default_horizon(max_episode_steps: int | None) -> int:
    """The open-loop horizon: the env's time limit (what the time-based policies must cover)."""
    if max_episode_steps is None or max_episode_steps < 2 or not math.isfinite(max_episode_steps):
        raise ValueError(f"max_episode_steps must be an integer >= 2, got {max_episode_steps!r}")
    return int(max_episode_steps)
