"""Finding the bad (and best) rollouts: the paper's Algorithm 1 as ``docs/theory.md`` resolves it.

Each sample becomes the feature ``[θ_k − μ, f(x_k)]`` where ``f`` rescales a per-sample value to the
policy's spread (eq. 4). Clustering these with k-means, averaging ``f`` per cluster and splitting the
cluster averages in two with a 1-D 2-means picks out the clusters that stand apart by reward: ``x = r``
finds the best clusters, ``x = 1/(r̃ + τ)`` (r̃ the rewards normalised to [0, 1]) the worst.

Everything here is deterministic (the KL guard re-solves with the same clusters): k-means starts from
the Var-Part initialisation (Su & Dy, 2007) — repeatedly split the cluster with the largest squared
error at the mean of its highest-variance coordinate — instead of random centres.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from dreps_gym.gaussian import Gaussian, floor_eigenvalues
from dreps_gym.limits import MAX_RHO, TAU_RANGE
from dreps_gym.numerics import all_finite, cholesky_lower, mean_of, within_range
from dreps_gym.validation import check_count, check_fraction, check_positive, check_samples, check_within

Selection = Literal["two-means", "fixed"]
_MAX_LLOYD_ITER = 100
#: Clusters with fewer members are dropped: one sample says nothing about a region.
MIN_MEMBERS = 2
#: Least weight of the policy's covariance in a cluster's (``low_shrinkage=0`` included): a cluster of
#: ≤ D members has a singular sample covariance, and a repulsor must stay a proper Gaussian.
MIN_SHRINKAGE = 1e-3
#: Features larger than this are clustered in units of a power of two (k-means' labels do not change,
#: and scaling by a power of two is exact): their squared distances would overflow float64.
_FEATURE_SCALE = 2.0**400
_FLOAT_MAX = float(np.finfo(np.float64).max)


class ClusterGaussian(Gaussian):
    """A Gaussian fitted to one cluster, remembering which samples it came from, their mean reward and
    their effective number ``n_eff`` (of the member weights its mean was fitted with)."""

    __slots__ = ("mean_reward", "members", "n_eff")

    def __init__(self, mean: np.ndarray, cov: np.ndarray, members: np.ndarray, mean_reward: float) -> None:
        super().__init__(mean, cov)
        self.members = members
        self.mean_reward = float(mean_reward)
        self.n_eff = float(members.size)


def transformed_value(values: np.ndarray, policy_cov: np.ndarray, rho: float) -> np.ndarray:
    """Eq. (4): ``ρ·sqrt(tr Σ)·(x − min x)/(max x − min x)``; zeros when x is constant.

    ``policy_cov`` is the policy's covariance matrix or, 1-D, its variances (a diagonal policy). The
    paper adds 1e-9 to the denominator to avoid a division by zero; testing the zero range instead
    keeps ``f`` independent of the rewards' scale.
    """
    values, lowest, highest, _ = within_range(values)
    spread = highest - lowest
    if spread == 0.0:
        return np.zeros_like(values)
    trace = float(policy_cov.sum() if policy_cov.ndim == 1 else policy_cov.trace())
    return (rho * float(np.sqrt(trace)) / spread) * (values - lowest)


def low_reward_value(rewards: np.ndarray, tau: float) -> np.ndarray:
    """``1/(r̃ + τ)``: decreasing in r, largest for the worst samples, finite for any sign of reward."""
    rewards, lowest, highest, _ = within_range(rewards)
    spread = highest - lowest
    normalised = (rewards - lowest) / spread if spread > 0.0 else np.zeros_like(rewards)
    return 1.0 / (normalised + tau)


def _squared_error(size: int, sums: np.ndarray, sq_total: float) -> float:
    """A group's squared error from its size, coordinate sums and total squared norm."""
    return sq_total - float(sums @ sums) / size


def var_part_centres(features: np.ndarray, n_clusters: int) -> np.ndarray:
    """Deterministic k-means initialisation by variance partitioning; may return fewer centres.

    Each group keeps its coordinate sums ``s`` and its total squared norm ``q``, so its squared error
    is ``q − |s|²/n`` without touching its points; only the group being split is gathered (for its
    highest-variance coordinate), and the right half's sums follow from the left half's by subtraction.
    """
    squares = features * features
    norms = squares.sum(axis=1)
    groups = [np.arange(features.shape[0])]
    sums, sq_totals = [features.sum(axis=0)], [float(norms.sum())]
    errors = [_squared_error(groups[0].size, sums[0], sq_totals[0])]
    while len(groups) < n_clusters and max(errors) > 0.0:
        index = errors.index(max(errors))
        group, group_sums = groups[index], sums[index]
        points = features[group]
        coordinate_errors = squares[group].sum(axis=0) - group_sums * group_sums / group.size
        column = points[:, int(np.argmax(coordinate_errors))]
        left = column <= column.sum() / group.size
        if np.count_nonzero(left) in (0, group.size):
            errors[index] = 0.0  # identical along every axis that matters: cannot be split
            continue
        left_group, right_group = group[left], group[~left]
        left_sums, left_sq = points[left].sum(axis=0), float(norms[left_group].sum())
        right_sums, right_sq = group_sums - left_sums, sq_totals[index] - left_sq
        groups[index], sums[index], sq_totals[index] = left_group, left_sums, left_sq
        errors[index] = _squared_error(left_group.size, left_sums, left_sq)
        groups.append(right_group)
        sums.append(right_sums)
        sq_totals.append(right_sq)
        errors.append(_squared_error(right_group.size, right_sums, right_sq))
    return np.array(sums) / np.array([[g.size] for g in groups], dtype=np.float64)


def kmeans(features: np.ndarray, n_clusters: int) -> np.ndarray:
    """Lloyd's k-means from the Var-Part centres; returns labels ``0..c'−1`` (c' ≤ c, no empty cluster).

    Each pass is a handful of array operations on a few hundred points, so it is written with as few as
    the arithmetic allows (this runs twice per update): ``|c|² − 2x·c`` is ``|x − c|²`` without the
    ``|x|²`` every centre shares, the factor −2 is folded into the points once (exactly: a power of two),
    and the counts come from ``bincount``.
    """
    centres = var_part_centres(features, n_clusters)
    one_hot = np.eye(centres.shape[0])
    doubled = -2.0 * features
    labels = np.full(features.shape[0], -1)
    counts = np.ones(centres.shape[0], dtype=np.int64)
    for _ in range(_MAX_LLOYD_ITER):
        distances = doubled @ centres.T
        distances += np.einsum("ij,ij->i", centres, centres)
        new_labels = distances.argmin(axis=1)
        if (new_labels == labels).all():
            break
        labels = new_labels
        counts = np.bincount(labels, minlength=centres.shape[0])
        sums = one_hot[labels].T @ features
        if counts.all():
            centres = sums / counts[:, None]
        else:  # an emptied centre stays where it was
            centres = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
    if counts.all():
        return labels
    return (counts > 0).cumsum()[labels] - 1  # consecutive labels for the occupied centres


def two_means_upper(values: np.ndarray) -> np.ndarray:
    """Indices of the upper group of an exact 1-D 2-means split of ``values`` (all of them if ≤ 1).

    ``values`` are the few cluster averages, so the scan over split points runs in plain Python: numpy's
    per-call overhead would dominate arrays this short.
    """
    order = values.argsort(kind="stable")
    if values.size <= 1 or values.max() == values.min():
        return order
    sorted_values = (values[order] - values.mean()).tolist()  # centred: prefix sums lose no precision
    best_split, best_explained, prefix = 1, -1.0, 0.0
    for split in range(1, values.size):
        prefix += sorted_values[split - 1]
        # Sum of squared errors = Σx² − (Σ_left)²/n_left − (Σ_right)²/n_right, and Σ_right = −Σ_left.
        explained = prefix * prefix * (1.0 / split + 1.0 / (values.size - split))
        if explained > best_explained:
            best_split, best_explained = split, explained
    return order[best_split:]


def _fit_cluster(
    thetas: np.ndarray,
    rewards: np.ndarray,
    weights: np.ndarray,
    members: np.ndarray,
    policy: Gaussian,
    shrinkage: float | None = None,
) -> ClusterGaussian:
    """WMLE of one cluster, its covariance shrunk toward the policy's by D/(n_eff + D).

    The shrinkage keeps a cluster with fewer effective members than dimensions well conditioned (never
    singular) while leaving a large cluster essentially its own covariance. A fixed ``shrinkage`` in
    [0, 1] overrides that rule (1: the cluster takes the policy's covariance, only its mean is its own);
    it is raised to at least :data:`MIN_SHRINKAGE`, so that even ``0`` gives a cluster of ≤ D members a
    covariance whose whitened eigenvalues are ≥ MIN_SHRINKAGE (positive definite, conditioned at most
    1/MIN_SHRINKAGE times worse than the policy's). If rounding still leaves it without a Cholesky
    factor (members at extreme scales), its eigenvalues are floored relative to its largest.
    """
    member_weights = weights[members]
    if not member_weights.sum() > 0.0:
        member_weights = np.ones(members.size)
    member_weights = member_weights / member_weights.sum()
    points = thetas[members]
    mean = member_weights @ points
    mean_reward = mean_of(rewards[members])
    n_eff = 1.0 / float(member_weights @ member_weights)
    shrink = policy.dim / (n_eff + policy.dim) if shrinkage is None else max(shrinkage, MIN_SHRINKAGE)
    if policy.is_diagonal:
        cluster = _diagonal_cluster(points, member_weights, mean, policy, shrink)
    elif shrink == 1.0:  # the policy's own (frozen) covariance and factor: nothing to recompute
        cluster = ClusterGaussian._from_arrays(mean, policy.cov, policy.chol)
    else:
        centred = points - mean
        _check_spread(centred)
        cov = (1.0 - shrink) * ((centred * member_weights[:, None]).T @ centred) + shrink * policy.cov
        if not all_finite(cov):
            raise ValueError("thetas: a cluster's covariance overflows float64")
        cov = 0.5 * (cov + cov.T)
        chol = cholesky_lower(cov)
        if chol is None:  # PD in exact arithmetic, not in floating point: members at extreme scales
            cov = floor_eigenvalues(cov)
        cluster = ClusterGaussian._from_arrays(mean, cov, chol)
    cluster.members, cluster.mean_reward, cluster.n_eff = members, mean_reward, n_eff
    return cluster


def _diagonal_cluster(
    points: np.ndarray, weights: np.ndarray, mean: np.ndarray, policy: Gaussian, shrink: float
) -> ClusterGaussian:
    """A diagonal policy's cluster: its members' weighted variances shrunk toward the policy's, O(m·D).

    At ``shrink == 1`` the cluster shares the policy's (frozen) variance array, which the dual's
    curvature row recognises as the policy's own shape.
    """
    if shrink == 1.0:
        return ClusterGaussian._from_variances(mean, policy.variances)
    centred = points - mean
    _check_spread(centred)
    variances = (1.0 - shrink) * (weights @ (centred * centred)) + shrink * policy.variances
    if not all_finite(variances):
        raise ValueError("thetas: a cluster's covariance overflows float64")
    return ClusterGaussian._from_variances(mean, np.maximum(variances, shrink * policy.variances))


def _in_safe_units(features: np.ndarray) -> np.ndarray:
    """``features`` divided by a power of two near their largest magnitude when that passes 2⁴⁰⁰, so the
    squared distances of k-means stay finite; as they are otherwise (the labels are the same either way)."""
    largest = float(np.abs(features).max())
    if largest <= _FEATURE_SCALE:
        return features
    return np.ldexp(features, -int(np.frexp(largest)[1]))


def _check_spread(centred: np.ndarray) -> None:
    """Refuse members whose weighted second moments would overflow float64, before computing them."""
    if float(np.abs(centred).max(initial=0.0)) > np.sqrt(_FLOAT_MAX / max(centred.size, 1)):
        raise ValueError("thetas: a cluster's covariance overflows float64")


def select_clusters(
    thetas: np.ndarray,
    rewards: np.ndarray,
    values: np.ndarray,
    policy: Gaussian,
    n_clusters: int,
    n_max: int,
    rho: float,
    selection: Selection,
    shrinkage: float | None = None,
) -> list[ClusterGaussian]:
    """Cluster ``[θ − μ, f(values)]``; return up to ``n_max`` clusters with the largest mean f, best first."""
    if n_max == 0:
        return []
    transformed = transformed_value(values, policy.variances if policy.is_diagonal else policy.cov, rho)
    features = np.column_stack([thetas - policy.mean, transformed])
    labels = kmeans(_in_safe_units(features), n_clusters)
    n_found = int(labels.max()) + 1
    sizes = np.bincount(labels, minlength=n_found)
    cluster_means = np.bincount(labels, weights=transformed, minlength=n_found) / sizes
    candidates = two_means_upper(cluster_means) if selection == "two-means" else np.arange(n_found)
    kept = sorted(
        (int(c) for c in candidates if sizes[c] >= MIN_MEMBERS), key=lambda c: (-cluster_means[c], c)
    )
    return [
        _fit_cluster(thetas, rewards, transformed, np.flatnonzero(labels == c), policy, shrinkage)
        for c in kept[:n_max]
    ]


def cluster_samples(
    thetas: np.ndarray,
    rewards: np.ndarray,
    policy: Gaussian,
    n_clusters: int,
    n_low: int,
    n_high: int,
    rho: float | None = None,
    tau: float = 0.1,
    selection: Selection = "two-means",
    low_shrinkage: float | None = 1.0,
) -> tuple[list[ClusterGaussian], list[ClusterGaussian]]:
    """Algorithm 1: the low-reward clusters (repulsors) and high-reward clusters (attractors).

    ``selection="two-means"`` keeps the clusters the 1-D 2-means puts in the better group, at most
    ``n_low``/``n_high`` of them; ``"fixed"`` always keeps the ``n_low``/``n_high`` best (the paper's
    "manually" chosen counts, e.g. nDREPS' three repulsive clusters). ``rho`` defaults to ``10/D``.

    ``low_shrinkage`` (default 1) is how far the repulsive clusters' covariances are pulled toward the
    policy's: at 1 a repulsor keeps only its mean, so g^{−ν/Λ} tilts π's exponent linearly away from it
    (π keeps q's shape) instead of widening π, which a narrow repulsor does. ``None`` applies the
    attractors' rule, D/(n_eff + D).
    """
    thetas, rewards = check_samples(thetas, rewards, policy.dim)
    n_clusters = check_count(n_clusters, "n_clusters", 1)
    n_low, n_high = check_count(n_low, "n_low"), check_count(n_high, "n_high")
    rho = 10.0 / policy.dim if rho is None else check_positive(rho, "rho", MAX_RHO)
    tau = check_within(tau, "tau", *TAU_RANGE)
    if selection not in ("two-means", "fixed"):
        raise ValueError(f"selection must be 'two-means' or 'fixed', got {selection!r}")
    if low_shrinkage is not None:
        low_shrinkage = check_fraction(low_shrinkage, "low_shrinkage")
    low_values = low_reward_value(rewards, tau)
    low = select_clusters(
        thetas, rewards, low_values, policy, n_clusters, n_low, rho, selection, low_shrinkage
    )
    high = select_clusters(thetas, rewards, rewards, policy, n_clusters, n_high, rho, selection)
    return low, high
