"""The paper's multi-modal reward (eq. 12) as a Gymnasium env, in 2-D or any dimension."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from envs.episodic import BatchInfo, EpisodicEnv
from envs.render import CanvasRenderer

#: Radius of the default triangle of optima around the origin.
DEFAULT_RADIUS = 1.5
#: Half-width of the action Box; the paper's runs (N(0, I) start, three optima at radius 1.5) never clip.
ACTION_LIMIT = 20.0


def default_optima(dim: int = 2, radius: float = DEFAULT_RADIUS) -> np.ndarray:
    """Three optima on an equilateral triangle of the given radius in the first two coordinates."""
    angles = np.radians([90.0, 210.0, 330.0])
    optima = np.zeros((3, dim))
    optima[:, 0], optima[:, 1] = radius * np.cos(angles), radius * np.sin(angles)
    return optima


def distances_to(thetas: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean distances ``(n, K)`` from each row of ``thetas`` to each row of ``points``."""
    return np.sqrt(((np.atleast_2d(thetas)[:, None, :] - points[None, :, :]) ** 2).sum(axis=2))


def reward_from_distances(to_centre: np.ndarray, to_optima: np.ndarray) -> np.ndarray:
    """Eq. (12) given the distances to the optima's mean ``(n,)`` and to each optimum ``(n, K)``."""
    return 10.0 * to_centre - 5.0 * to_optima.sum(axis=1)


def multimodal_reward(thetas: np.ndarray, optima: np.ndarray) -> np.ndarray:
    """Eq. (12): ``10‖ψ̄ − θ‖ − 5 Σ_i ‖ψ_i − θ‖`` for each row of ``thetas``, ψ̄ the optima's mean."""
    thetas = np.atleast_2d(thetas)
    to_centre = np.linalg.norm(thetas - optima.mean(axis=0), axis=1)
    return reward_from_distances(to_centre, distances_to(thetas, optima))


class MultimodalEnv(EpisodicEnv):
    """Multi-modal reward of the DREPS paper (eq. 12): pick a point θ, get a reward with K optima.

    With the default three optima the reward is highest (≈ −10.98) at each optimum and lowest between
    them, which is what makes REPS average between two solutions and stall.

    ## Action Space
    | shape | meaning | range |
    |---|---|---|
    | ``(D,)`` float32 | the point θ (the policy parameters) | ``[-20, 20]`` per coordinate |

    ## Observation Space
    | shape | meaning |
    |---|---|
    | ``(1,)`` float32 | constant context ``0`` (the task has no state) |

    ## Reward
    | term | value |
    |---|---|
    | eq. (12) | ``10‖ψ̄ − θ‖ − 5 Σ_i ‖ψ_i − θ‖`` (ψ̄ the mean of the optima ψ_i) |

    ## Episode
    One step: ``terminated=True``, ``truncated=False``. ``info``: ``nearest_optimum`` (index),
    ``distance`` (to it), ``clipped``.

    ## Arguments
    ``psi``: ``(K, D)`` optima (default: three on a triangle of radius 1.5 around the origin, D=2);
    ``dim``: dimension when ``psi`` is not given (extra coordinates of the default optima are 0);
    ``render_mode``: ``"rgb_array"`` draws the landscape (first two coordinates), the last batch of
    samples and the policy's 2-σ ellipse (the one set by ``set_render_policy``, else the batch's).
    """

    def __init__(self, psi: np.ndarray | None = None, dim: int = 2, render_mode: str | None = None) -> None:
        super().__init__(render_mode)
        optima = default_optima(int(dim)) if psi is None else np.array(psi, dtype=np.float64)
        if optima.ndim != 2 or optima.shape[0] < 1 or optima.shape[1] < 1:
            raise ValueError(f"psi must be a (K, D) array of optima, got shape {optima.shape}")
        if not np.all(np.isfinite(optima)):
            raise ValueError("psi contains NaN or inf")
        if np.any(np.abs(optima) >= ACTION_LIMIT):
            raise ValueError(f"psi must lie inside the action box |θ_i| < {ACTION_LIMIT}")
        self.psi = optima
        self._centre = optima.mean(axis=0)
        dim = optima.shape[1]
        self.action_space = spaces.Box(-ACTION_LIMIT, ACTION_LIMIT, shape=(dim,), dtype=np.float32)
        self._renderer: CanvasRenderer | None = None

    @property
    def optimum_reward(self) -> float:
        """The best reward over the optima (the global maximum for the default triangle)."""
        return float(multimodal_reward(self.psi, self.psi).max())

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        distances = distances_to(thetas, self.psi)
        rewards = reward_from_distances(np.linalg.norm(thetas - self._centre, axis=1), distances)
        nearest = np.argmin(distances, axis=1)
        return rewards, {"nearest_optimum": nearest, "distance": distances[np.arange(len(thetas)), nearest]}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = CanvasRenderer.for_function(
                lambda pts: multimodal_reward(self._lift(pts), self.psi), extent=4.0
            )
        samples = None if self._last_batch is None else self._last_batch[:, :2]
        policy = self.render_policy()
        ellipse = None if policy is None else (policy[0][:2], policy[1][:2, :2])
        ellipses = [] if ellipse is None else [ellipse]
        return self._renderer.draw(samples=samples, ellipses=ellipses, marks=self.psi[:, :2])

    def _lift(self, points: np.ndarray) -> np.ndarray:
        """Embed 2-D plot points into the task's space (other coordinates at the optima's mean)."""
        lifted = np.tile(self.psi.mean(axis=0), (len(points), 1))
        lifted[:, :2] = points
        return lifted

    def close(self) -> None:
        self._renderer = None
