"""Batched discrete Dynamic Movement Primitives (Ijspeert et al. 2013 form).

Policy search evaluates thousands of weight vectors per update, so the DMP here is built for batches:
the transformation system is linear in its state and in the forcing term, hence the whole semi-implicit
Euler integration is a fixed linear map of (start, goal, start velocity, weights). That map is computed
once per DMP (by integrating unit responses) and every rollout afterwards is one matrix product —
bit-for-bit the same numbers as stepping the integrator, orders of magnitude faster.

Transformation system (per DoF, τ = execution time):

    τ² ÿ = α_z (β_z (g − y) − τ ẏ) + f(x),       f(x) = x · Σ_i ψ_i(x) w_i / Σ_i ψ_i(x)

Canonical system τ ẋ = −α_x x, x(0) = 1, so x(t) = exp(−α_x t / τ). The Gaussians ψ_i are centred at the
phase values of times equally spaced over [0, τ], with widths chosen so that neighbours overlap at
``overlap``. The forcing term is *not* scaled by (g − y₀): the bottle task moves the lateral DoF, whose
start and goal coincide, so an amplitude-scaled forcing term could not move it at all. With w = 0 every DoF
follows the same critically damped shape, so the path is exactly the straight segment start → goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Internal integration steps per output step; the default output dt = 0.01 s gives 1 ms Euler steps.
DEFAULT_SUBSTEPS = 10


@dataclass(frozen=True)
class DMPRollout:
    """Positions, velocities and accelerations of a batch of rollouts, each of shape ``(n, T, dofs)``."""

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


class DMP:
    """A discrete DMP over ``n_dofs`` degrees of freedom that integrates batches of weight vectors.

    Weights have shape ``(n_dofs, n_basis)`` for one rollout or ``(n, n_dofs, n_basis)`` for a batch.
    Outputs are sampled on :attr:`times` (``0, dt, ..., execution_time``).
    """

    def __init__(
        self,
        n_dofs: int,
        n_basis: int,
        execution_time: float = 1.0,
        dt: float = 0.01,
        alpha_z: float = 25.0,
        beta_z: float | None = None,
        alpha_x: float | None = None,
        overlap: float = 0.8,
        substeps: int = DEFAULT_SUBSTEPS,
    ) -> None:
        if n_dofs < 1 or n_basis < 2:
            raise ValueError(f"need n_dofs >= 1 and n_basis >= 2, got {n_dofs}, {n_basis}")
        if execution_time <= 0 or dt <= 0 or substeps < 1:
            raise ValueError("execution_time, dt and substeps must be positive")
        n_steps = round(execution_time / dt)
        if not math.isclose(n_steps * dt, execution_time, rel_tol=1e-9):
            raise ValueError(f"execution_time {execution_time} is not a multiple of dt {dt}")
        if not 0.0 < overlap < 1.0:
            raise ValueError(f"overlap must be in (0, 1), got {overlap}")
        self.n_dofs, self.n_basis = int(n_dofs), int(n_basis)
        self.execution_time, self.dt, self.substeps = float(execution_time), float(dt), int(substeps)
        self.alpha_z = float(alpha_z)
        self.beta_z = self.alpha_z / 4.0 if beta_z is None else float(beta_z)
        # Default: the phase has decayed to 1 % at the end, so the forcing term fades out and the DMP settles.
        self.alpha_x = -math.log(0.01) if alpha_x is None else float(alpha_x)
        self.times = np.arange(n_steps + 1) * self.dt
        self.centers, self.widths = self._basis_parameters(overlap)
        self._responses = self._unit_responses()

    # ------------------------------------------------------------------ basis and phase
    def phase(self, t: np.ndarray) -> np.ndarray:
        """Canonical system x(t) = exp(−α_x t / τ) (the closed form of τ ẋ = −α_x x, x(0) = 1)."""
        return np.exp(-self.alpha_x * np.asarray(t, dtype=np.float64) / self.execution_time)

    def _basis_parameters(self, overlap: float) -> tuple[np.ndarray, np.ndarray]:
        """Centres at phases of equally spaced times; each width makes the next Gaussian see ``overlap``."""
        centers = self.phase(np.linspace(0.0, self.execution_time, self.n_basis))
        widths = np.empty(self.n_basis)
        widths[:-1] = -math.log(overlap) / np.diff(centers) ** 2
        widths[-1] = widths[-2]
        return centers, widths

    def forcing_features(self, t: np.ndarray) -> np.ndarray:
        """Φ(t) of shape ``(len(t), n_basis)`` with f(t) = Φ(t) @ w: phase times normalised Gaussians."""
        x = self.phase(t)[:, None]
        activations = np.exp(-self.widths * (x - self.centers) ** 2)
        return x * activations / activations.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------ the linear integrator
    def _euler_matrices(self) -> tuple[np.ndarray, np.ndarray, float]:
        """One semi-implicit Euler step on s = (y − g, ẏ): s' = A s + b f (velocity first, then position)."""
        h = self.dt / self.substeps
        tau = self.execution_time
        stiffness = self.alpha_z * self.beta_z / tau**2
        damping = self.alpha_z / tau
        A = np.array([[1.0 - h * h * stiffness, h - h * h * damping], [-h * stiffness, 1.0 - h * damping]])
        b = np.array([h * h, h]) / tau**2
        return A, b, h

    def _unit_responses(self) -> np.ndarray:
        """Responses (position, velocity, acceleration) to unit initial error, velocity and each weight.

        Columns: 0 = unit (y₀ − g), 1 = unit ẏ₀, 2.. = unit weight of each basis function. Shape
        ``(3, T, 2 + n_basis)``. The integrator is run once here, vectorised over the columns.
        """
        A, b, h = self._euler_matrices()
        n_cols = 2 + self.n_basis
        state = np.zeros((2, n_cols))
        state[0, 0], state[1, 1] = 1.0, 1.0
        n_out = len(self.times)
        out = np.zeros((3, n_out, n_cols))
        internal_times = np.arange(1, (n_out - 1) * self.substeps + 1) * h
        forcing = np.zeros((len(internal_times), n_cols))
        forcing[:, 2:] = self.forcing_features(internal_times)
        out[0, 0], out[1, 0] = state[0], state[1]
        out[2, 0] = self._acceleration(state, self._forcing_at_start())
        for k in range(len(internal_times)):
            state = A @ state + np.outer(b, forcing[k])
            if (k + 1) % self.substeps == 0:
                j = (k + 1) // self.substeps
                out[0, j], out[1, j] = state[0], state[1]
                out[2, j] = self._acceleration(state, forcing[k])
        return out

    def _forcing_at_start(self) -> np.ndarray:
        forcing = np.zeros(2 + self.n_basis)
        forcing[2:] = self.forcing_features(np.zeros(1))[0]
        return forcing

    def _acceleration(self, state: np.ndarray, forcing: np.ndarray) -> np.ndarray:
        tau = self.execution_time
        return (self.alpha_z * (-self.beta_z * state[0] - tau * state[1]) + forcing) / tau**2

    # ------------------------------------------------------------------ public API
    def rollout(
        self,
        weights: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        start_velocity: np.ndarray | None = None,
    ) -> DMPRollout:
        """Integrate a batch of weight arrays; returns arrays of shape ``(n, T, n_dofs)``.

        ``weights``: ``(n_dofs, n_basis)`` or ``(n, n_dofs, n_basis)``; ``start``/``goal``/``start_velocity``:
        ``(n_dofs,)`` (shared) or ``(n, n_dofs)``.
        """
        return DMPRollout(*(self._response(kind, weights, start, goal, start_velocity) for kind in range(3)))

    def positions(
        self,
        weights: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        start_velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """Only the positions ``(n, T, n_dofs)`` of :meth:`rollout` (a third of the work)."""
        return self._response(0, weights, start, goal, start_velocity)

    def _response(
        self,
        kind: int,
        weights: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        start_velocity: np.ndarray | None,
    ) -> np.ndarray:
        """Position (kind 0), velocity (1) or acceleration (2) of a batch as a linear map of its inputs."""
        w = self._check_weights(weights)
        start_, goal_ = self._per_rollout(start, len(w)), self._per_rollout(goal, len(w))
        r = self._responses[kind]
        out = np.einsum("tb,ndb->ntd", r[:, 2:], w, optimize=True)
        out += r[:, 0][None, :, None] * (start_ - goal_)[:, None, :]
        if start_velocity is not None:
            out += r[:, 1][None, :, None] * self._per_rollout(start_velocity, len(w))[:, None, :]
        if kind == 0:
            out += goal_[:, None, :]
        return out

    def integrate_stepwise(self, weights: np.ndarray, start: np.ndarray, goal: np.ndarray) -> DMPRollout:
        """Reference: step the Euler integrator explicitly (batched). Slow; used to check :meth:`rollout`."""
        w = self._check_weights(weights)
        start_, goal_ = self._per_rollout(start, len(w)), self._per_rollout(goal, len(w))
        h = self.dt / self.substeps
        tau = self.execution_time
        n_out = len(self.times)
        y, yd = start_.copy(), np.zeros_like(start_)
        pos, vel, acc = (np.empty((len(w), n_out, self.n_dofs)) for _ in range(3))
        f = w @ self.forcing_features(np.zeros(1))[0]
        pos[:, 0], vel[:, 0] = y, yd
        acc[:, 0] = (self.alpha_z * (self.beta_z * (goal_ - y) - tau * yd) + f) / tau**2
        for j in range(1, n_out):
            for s in range(1, self.substeps + 1):
                t = ((j - 1) * self.substeps + s) * h
                f = w @ self.forcing_features(np.array([t]))[0]
                ydd = (self.alpha_z * (self.beta_z * (goal_ - y) - tau * yd) + f) / tau**2
                yd = yd + h * ydd
                y = y + h * yd
            pos[:, j], vel[:, j] = y, yd
            acc[:, j] = (self.alpha_z * (self.beta_z * (goal_ - y) - tau * yd) + f) / tau**2
        return DMPRollout(pos, vel, acc)

    def fit(self, demo_positions: np.ndarray, dt: float, regularization: float = 1e-8) -> np.ndarray:
        """Least-squares weights ``(n_dofs, n_basis)`` reproducing a demonstration ``(T_demo, n_dofs)``.

        The demo's own duration plays the role of τ during the fit; because the transformation system is
        written in τ-scaled form, the same weights replay the demo's *shape* at this DMP's execution time.
        Start and goal of the replay are ``demo_positions[0]`` and ``demo_positions[-1]``.
        """
        demo = np.asarray(demo_positions, dtype=np.float64)
        if demo.ndim != 2 or demo.shape[1] != self.n_dofs or len(demo) < 3:
            raise ValueError(f"demo_positions must have shape (T >= 3, {self.n_dofs}), got {demo.shape}")
        if not np.all(np.isfinite(demo)) or dt <= 0:
            raise ValueError("demo_positions must be finite and dt positive")
        tau = (len(demo) - 1) * dt
        velocity = np.gradient(demo, dt, axis=0)
        velocity[-1] = 0.0  # the DMP ends at rest
        acceleration = np.gradient(velocity, dt, axis=0)
        target = tau**2 * acceleration - self.alpha_z * (self.beta_z * (demo[-1] - demo) - tau * velocity)
        x = np.exp(-self.alpha_x * np.arange(len(demo)) * dt / tau)
        activations = np.exp(-self.widths * (x[:, None] - self.centers) ** 2)
        features = x[:, None] * activations / activations.sum(axis=1, keepdims=True)
        gram = features.T @ features + regularization * np.eye(self.n_basis)
        return np.linalg.solve(gram, features.T @ target).T

    def position_basis(self) -> np.ndarray:
        """``(T, n_basis)``: the position response to a unit weight (same for every DoF).

        Positions are ``free motion + position_basis() @ w`` per DoF; environments use it to normalise
        the influence of each weight when scaling policy parameters.
        """
        return self._responses[0, :, 2:].copy()

    # ------------------------------------------------------------------ helpers
    def _check_weights(self, weights: np.ndarray) -> np.ndarray:
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim == 2:
            w = w[None]
        if w.ndim != 3 or w.shape[1:] != (self.n_dofs, self.n_basis):
            raise ValueError(
                f"weights must have shape ({self.n_dofs}, {self.n_basis}) or"
                f" (n, {self.n_dofs}, {self.n_basis}), got {np.shape(weights)}"
            )
        return w

    def _per_rollout(self, value: np.ndarray, n: int) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape == (self.n_dofs,):
            return np.broadcast_to(arr, (n, self.n_dofs)).copy()
        if arr.shape == (n, self.n_dofs):
            return arr.copy()
        raise ValueError(f"expected shape ({self.n_dofs},) or ({n}, {self.n_dofs}), got {arr.shape}")
