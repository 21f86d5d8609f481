"""The paper's multi-modal reward (eq. 12) as a Gymnasium env, in 2-D or any dimension."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from dreps_gym.limits import MAX_DIM, MAX_OPTIMA
from dreps_gym.validation import check_count
from envs import checks
from envs.episodic import BatchInfo, EpisodicEnv
from envs.render import ELLIPSE_COLOURS, CanvasRenderer, Colour

POLICY_COLOUR: Colour = ELLIPSE_COLOURS[0]
LOW_COLOUR: Colour = (230, 40, 230)
HIGH_COLOUR: Colour = (250, 250, 250)

#: Radius of the default triangle of optima around the origin.
DEFAULT_RADIUS = 1.5
#: Half-width of the action Box; the paper's runs (N(0, I) start, three optima at radius 1.5) never clip.
ACTION_LIMIT = 20.0
#: Eq. (12)'s weights: the distance to the optima's mean counts 10/3 per optimum (10 for the paper's
#: three), the distance to each optimum 5.
CENTRE_WEIGHT_PER_OPTIMUM = 10.0 / 3.0
OPTIMUM_WEIGHT = 5.0


def default_optima(dim: int = 2, radius: float = DEFAULT_RADIUS, n_optima: int = 3) -> np.ndarray:
    """``n_optima`` (K) optima at distance ``radius`` from the origin, all equivalent by symmetry.

    K ≤ 3, or too few dimensions for a simplex (D < K − 1): a regular K-gon in the first two coordinates,
    first vertex on +y (K = 3 is the paper's triangle, vertices at 90°, 210°, 330°). Otherwise a regular
    simplex in the first K − 1 coordinates, so every pair of optima is equally far apart. Either way a
    symmetry of the set maps any optimum onto any other, hence all have the same reward.
    """
    dim = check_count(dim, "dim", 2, MAX_DIM)
    n_optima = check_count(n_optima, "n_optima", 1, MAX_OPTIMA)
    radius = checks.real("radius", radius, 0.0, ACTION_LIMIT / 2, strict_low=True)
    optima = np.zeros((n_optima, dim))
    if n_optima <= 3 or dim < n_optima - 1:
        angles = np.radians(90.0 + 360.0 * np.arange(n_optima) / n_optima)
        optima[:, 0], optima[:, 1] = radius * np.cos(angles), radius * np.sin(angles)
    else:
        optima[:, : n_optima - 1] = radius * _simplex_vertices(n_optima)
    return optima


def _simplex_vertices(k: int) -> np.ndarray:
    """``(k, k − 1)`` vertices of a regular simplex with unit circumradius, centred at the origin.

    The vertices are the standard basis vectors of R^k expressed in the Helmert basis of the plane
    orthogonal to (1, …, 1): deterministic, and exactly centred.
    """
    helmert = np.zeros((k - 1, k))
    for row in range(1, k):
        helmert[row - 1, :row] = 1.0
        helmert[row - 1, row] = -row
        helmert[row - 1] /= np.sqrt(row * (row + 1.0))
    return helmert.T / np.sqrt((k - 1) / k)


def distances_to(thetas: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean distances ``(n, K)`` from each row of ``thetas`` to each row of ``points``."""
    return np.sqrt(((np.atleast_2d(thetas)[:, None, :] - points[None, :, :]) ** 2).sum(axis=2))


def reward_from_distances(to_centre: np.ndarray, to_optima: np.ndarray) -> np.ndarray:
    """Eq. (12) given the distances to the optima's mean ``(n,)`` and to each of the K optima ``(n, K)``.

    ``(10K/3)‖ψ̄ − θ‖ − 5 Σ_i ‖ψ_i − θ‖``: for K = 3 exactly the paper's ``10‖ψ̄ − θ‖ − 5 Σ_i ‖ψ_i − θ‖``.
    Keeping the paper's weight *per optimum* is what keeps every optimum a local maximum for other K:
    with a fixed 10, the pull of four other optima (5 each) outweighs the centre's push at a vertex of
    a 5-simplex (10 − 20·√(5/8) ≈ −5.8, steeper than the optimum's own cone of 5).
    """
    centre_weight = CENTRE_WEIGHT_PER_OPTIMUM * to_optima.shape[1]
    return centre_weight * to_centre - OPTIMUM_WEIGHT * to_optima.sum(axis=1)


def multimodal_reward(thetas: np.ndarray, optima: np.ndarray) -> np.ndarray:
    """Eq. (12) for each row of ``thetas`` (see :func:`reward_from_distances`), ψ̄ the optima's mean."""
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
    ``n_optima`` (K) and ``radius``: the default optima (:func:`default_optima`; ignored with ``psi``);
    ``render_mode``: ``"rgb_array"`` draws the landscape (first two coordinates), the last batch of
    samples, the policy's 2-σ ellipse (the one set by ``set_render_policy``, else the batch's) and the
    clusters given to ``set_render_policy``.

    ``dim`` must be an integer in [2, 10,000] (``TypeError`` for 2.7, ``ValueError`` for 0, 1 or more):
    eq. (12) needs its optima spread in at least two dimensions to have K equal maxima with a low valley
    between them; ``n_optima`` is at most 1,000 (the bounds of :mod:`dreps_gym.limits`).

    N-D family (the paper's scalability study): ``MultimodalEnv(dim=D, n_optima=K)``, e.g. D = 5, 10, 20
    and K = 3, 5. All K optima have the same reward, :attr:`optimum_reward`, and each is a local (and,
    checked numerically, global) maximum; the centre weight is 10K/3 (see :func:`reward_from_distances`).

    ## Version History

    * v0: initial version (dreps-gym 0.1.0): the paper's eq. (12) and its N-D family with K optima.
    """

    def __init__(
        self,
        psi: np.ndarray | None = None,
        dim: int = 2,
        render_mode: str | None = None,
        n_optima: int = 3,
        radius: float = DEFAULT_RADIUS,
    ) -> None:
        super().__init__(render_mode)
        optima = default_optima(dim, radius, n_optima) if psi is None else _check_psi(psi)
        self.psi = optima
        self._centre = optima.mean(axis=0)
        dim = optima.shape[1]
        self.action_space = spaces.Box(-ACTION_LIMIT, ACTION_LIMIT, shape=(dim,), dtype=np.float32)
        self._renderer: CanvasRenderer | None = None

    @property
    def optimum_reward(self) -> float:
        """The best reward over the optima: the global maximum for the default optima (any D, K), where
        every optimum has this same reward (tests check it numerically)."""
        return float(multimodal_reward(self.psi, self.psi).max())

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        distances = distances_to(thetas, self.psi)
        rewards = reward_from_distances(np.linalg.norm(thetas - self._centre, axis=1), distances)
        nearest = np.argmin(distances, axis=1)
        return rewards, {"nearest_optimum": nearest, "distance": distances[np.arange(len(thetas)), nearest]}

    def render(self) -> np.ndarray | None:
        """The landscape (first two coordinates), the last batch, the policy's 2-σ ellipse (red) and the
        last update's clusters given to :meth:`set_render_policy` (repulsive magenta, attractive white)."""
        self.ensure_open("render")
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = CanvasRenderer.for_function(
                lambda pts: multimodal_reward(self._lift(pts), self.psi), extent=4.0
            )
        samples = None if self._last_batch is None else self._last_batch[:, :2]
        policy = self.render_policy()
        low, high = self.render_clusters()
        ellipses = ([] if policy is None else [policy]) + list(low) + list(high)
        colours = [POLICY_COLOUR] * (policy is not None) + [LOW_COLOUR] * len(low) + [HIGH_COLOUR] * len(high)
        return self._renderer.draw(
            samples=samples, ellipses=ellipses, marks=self.psi[:, :2], ellipse_colours=colours
        )

    def _lift(self, points: np.ndarray) -> np.ndarray:
        """Embed 2-D plot points into the task's space (other coordinates at the optima's mean)."""
        lifted = np.tile(self.psi.mean(axis=0), (len(points), 1))
        lifted[:, :2] = points
        return lifted

    def close(self) -> None:
        self._renderer = None
        super().close()


def _check_psi(psi: object) -> np.ndarray:
    """User-given optima as a finite ``(K, D)`` array inside the action box, D ≥ 2."""
    try:
        optima = np.array(psi, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(f"psi must be a (K, D) array of numbers, got {psi!r}") from err
    if optima.ndim != 2 or not (1 <= optima.shape[0] <= MAX_OPTIMA and 2 <= optima.shape[1] <= MAX_DIM):
        raise ValueError(
            f"psi must be a (K, D) array of optima, 1 <= K <= {MAX_OPTIMA}, 2 <= D <= {MAX_DIM}, "
            f"got shape {optima.shape}"
        )
    if not np.all(np.isfinite(optima)):
        raise ValueError("psi contains NaN or inf")
    if np.any(np.abs(optima) >= ACTION_LIMIT):
        raise ValueError(f"psi must lie inside the action box |θ_i| < {ACTION_LIMIT}")
    return optima
