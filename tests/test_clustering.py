"""Clustering (Algorithm 1): determinism, order independence, and that it finds the bad region."""

from __future__ import annotations

import numpy as np
import pytest

from dreps_gym import Gaussian, cluster_samples
from dreps_gym.clustering import (
    kmeans,
    low_reward_value,
    transformed_value,
    two_means_upper,
    var_part_centres,
)


def test_same_input_same_clusters_and_independent_of_sample_order(batch, policy) -> None:
    thetas, rewards = batch
    first = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    second = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    order = np.random.default_rng(7).permutation(len(rewards))
    permuted = cluster_samples(thetas[order], rewards[order], policy, 6, 4, 1)
    for a, b, c in zip(
        [*first[0], *first[1]], [*second[0], *second[1]], [*permuted[0], *permuted[1]], strict=True
    ):
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.cov, b.cov)
        np.testing.assert_allclose(a.mean, c.mean, atol=1e-12)


def test_low_clusters_sit_in_the_bad_middle_and_high_clusters_near_an_optimum(batch, policy) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    assert 1 <= len(low) <= 4 and len(high) == 1
    assert max(g.mean_reward for g in low) < min(g.mean_reward for g in high)
    assert low[0].mean_reward < np.median(rewards) < high[0].mean_reward
    for cluster in [*low, *high]:
        assert np.linalg.eigvalsh(cluster.cov)[0] > 0
        assert cluster.members.size >= 2


def test_fixed_selection_keeps_the_requested_count(batch, policy) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, 6, 3, 0, selection="fixed")
    assert len(low) == 3 and high == []
    means = [g.mean_reward for g in low]
    assert means == sorted(means)  # worst first


def test_reward_transforms() -> None:
    rewards = np.array([-30.0, -20.0, -10.0])
    low = low_reward_value(rewards, 0.1)
    assert low[0] == pytest.approx(10.0) and low[2] == pytest.approx(1 / 1.1)
    f = transformed_value(rewards, np.eye(2), rho=5.0)
    np.testing.assert_allclose(f, 5.0 * np.sqrt(2) * np.array([0, 0.5, 1.0]))
    np.testing.assert_array_equal(transformed_value(np.ones(3), np.eye(2), 5.0), np.zeros(3))


def test_kmeans_separates_obvious_groups_and_two_means_splits_values() -> None:
    points = np.concatenate([np.zeros((5, 2)), np.full((5, 2), 10.0), np.array([[0.0, 10.0]] * 5)])
    labels = kmeans(points + 0.01 * np.arange(15)[:, None], 3)
    assert len(set(labels.tolist())) == 3
    assert all(len(set(labels[i : i + 5].tolist())) == 1 for i in (0, 5, 10))
    assert sorted(two_means_upper(np.array([0.1, 5.0, 0.2, 4.8])).tolist()) == [1, 3]


def test_flat_rewards_and_tiny_batches_do_not_break_clustering() -> None:
    policy = Gaussian(np.zeros(3), np.eye(3))
    thetas = np.random.default_rng(0).normal(size=(4, 3))
    low, high = cluster_samples(thetas, np.zeros(4), policy, 6, 4, 1)
    for cluster in [*low, *high]:
        assert np.all(np.isfinite(cluster.cov))


def test_bad_arguments(batch, policy) -> None:
    thetas, rewards = batch
    with pytest.raises(ValueError, match="n_clusters"):
        cluster_samples(thetas, rewards, policy, 0, 1, 1)
    with pytest.raises(ValueError, match="selection"):
        cluster_samples(thetas, rewards, policy, 3, 1, 1, selection="random")
    with pytest.raises(ValueError, match="rewards contain NaN"):
        cluster_samples(thetas, np.full(len(rewards), np.nan), policy, 3, 1, 1)


def test_repulsors_take_the_policy_covariance_by_default_attractors_their_own(batch, policy) -> None:
    thetas, rewards = batch
    low, high = cluster_samples(thetas, rewards, policy, 6, 4, 1)
    for cluster in low:
        np.testing.assert_allclose(cluster.cov, policy.cov)
    assert not np.allclose(high[0].cov, policy.cov)
    own_low, _ = cluster_samples(thetas, rewards, policy, 6, 4, 1, low_shrinkage=None)
    assert not np.allclose(own_low[0].cov, policy.cov)
    with pytest.raises(ValueError, match="low_shrinkage"):
        cluster_samples(thetas, rewards, policy, 6, 4, 1, low_shrinkage=1.5)


def test_two_means_is_the_exact_best_split() -> None:
    rng = np.random.default_rng(5)
    for size in range(2, 9):
        values = rng.normal(size=size) * 10.0 ** rng.integers(-3, 4)
        ordered = np.sort(values)
        errors = [
            ((ordered[:k] - ordered[:k].mean()) ** 2).sum() + ((ordered[k:] - ordered[k:].mean()) ** 2).sum()
            for k in range(1, size)
        ]
        upper = np.sort(values[two_means_upper(values)])
        np.testing.assert_array_equal(upper, ordered[int(np.argmin(errors)) + 1 :])


def test_var_part_centres_split_the_widest_group_at_its_mean() -> None:
    points = np.array([[0.0, 0.0], [0.0, 1.0], [10.0, 0.0], [10.0, 1.0], [30.0, 0.0], [30.0, 1.0]])
    centres = var_part_centres(points, 3)
    expected = [[0.0, 0.5], [10.0, 0.5], [30.0, 0.5]]  # x splits at its mean 40/3, then the left group at 5
    np.testing.assert_allclose(sorted(centres.tolist()), expected)
    assert var_part_centres(np.ones((4, 2)), 3).shape == (1, 2)  # identical points: one centre


def plain_lloyd(features: np.ndarray, n_clusters: int) -> np.ndarray:
    """Lloyd's k-means as the textbook writes it (full squared distances, explicit means), from the
    same Var-Part centres, with the same relabelling of the occupied centres."""
    centres = var_part_centres(features, n_clusters)
    labels = np.full(len(features), -1)
    for _ in range(100):
        distances = ((features[:, None, :] - centres[None]) ** 2).sum(axis=2)
        new_labels = distances.argmin(axis=1)
        if (new_labels == labels).all():
            break
        labels = new_labels
        for c in range(len(centres)):
            if (labels == c).any():
                centres[c] = features[labels == c].mean(axis=0)
    return np.unique(labels, return_inverse=True)[1]


@pytest.mark.parametrize("seed", range(8))
def test_kmeans_finds_the_labels_of_plain_lloyd(seed: int) -> None:
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=3.0, size=(5, 6))
    features = np.concatenate([c + rng.normal(size=(40, 6)) for c in centres])
    features[:, -1] = np.floor(features[:, -1])  # a stepped column, as a stepped reward gives
    np.testing.assert_array_equal(kmeans(features, 6), plain_lloyd(features, 6))
