"""The saved reuse buffer of the REPS family, cross-checked when it is restored.

Each array of a saved buffer can be well-formed on its own and the whole still break the first ``tell``
after loading: a batch id no policy was saved for (a ``KeyError`` in the mixture weights), fewer rewards
than samples, more samples than the strategy keeps. A file never written by ``save`` is refused here,
naming the field, instead of surfacing in ``learn()``.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def check_reuse_buffer(
    thetas: np.ndarray,
    rewards: np.ndarray,
    batches: np.ndarray,
    batch_ids: Any,
    n_policies: int,
    n_updates: int,
    capacity: int,
) -> None:
    """``buffer_thetas``, ``buffer_rewards`` and ``buffer_batch`` describe the same samples, at most
    ``capacity`` of them, each drawn by one of the ``batch_ids`` (distinct update numbers below
    ``n_updates``, one saved policy each)."""
    if rewards.ndim != 1 or batches.ndim != 1 or not len(thetas) == len(rewards) == len(batches):
        raise ValueError(
            f"strategy.buffer_rewards / strategy.buffer_batch: the buffer holds {len(thetas)} samples "
            f"(buffer_thetas) but {rewards.shape} rewards and {batches.shape} batch ids"
        )
    if len(thetas) > capacity:
        raise ValueError(f"strategy.buffer_thetas: {len(thetas)} samples, more than n_reuse = {capacity}")
    ids = _batch_ids(batch_ids, n_updates)
    if len(ids) != n_policies:
        raise ValueError(
            f"batch_ids: {len(ids)} ids for {n_policies} saved policies (batch_means, batch_covs)"
        )
    unknown = sorted(set(np.unique(batches).tolist()) - set(ids))
    if unknown:
        raise ValueError(f"strategy.buffer_batch: batch {unknown[0]} has no saved policy (batch_ids {ids})")


def _batch_ids(value: Any, n_updates: int) -> list[int]:
    if not isinstance(value, list) or not all(type(v) is int for v in value):
        raise ValueError(f"batch_ids: must be a list of integers, got {str(value)[:60]}")
    if len(set(value)) != len(value) or any(not 0 <= v < n_updates for v in value):
        raise ValueError(f"batch_ids: must be distinct update numbers in [0, {n_updates}), got {value[:10]}")
    return value
