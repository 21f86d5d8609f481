"""Random search: the floor every learning strategy must beat on a budget."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from dreps_gym import Gaussian
from dreps_gym.validation import check_samples
from trainers.strategies.base import Strategy, StrategyState, check_population, common_info


class RandomSearch(Strategy):
    """Pure random search: always sample the initial distribution; the policy mean is the best θ so far.

    The floor any learning strategy must beat on a budget: same sampling, no learning. The policy's
    covariance stays the initial one.

    The reported mean is the best *evaluated* point, and the initial mean is one of them: until the
    first ``tell``, every ``ask`` returns the initial mean itself as its first row (the others are
    random), so its reward is measured within the budget like any sample's, and the mean only moves to
    a sample that beats it. Ask/tell stay pure (the strategy never evaluates anything) and the mean can
    never end worse than the demonstration it started from.
    """

    name = "random"
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        if params:
            raise ValueError(f"unknown parameter(s) for strategy 'random': {', '.join(sorted(params))}")
        self.params: dict[str, Any] = {}
        self._sampling = self.policy
        self.best_reward = -np.inf

    def ask(self, n: int) -> np.ndarray:
        thetas = self._sampling.sample(check_population(n), self._rng)
        if self.n_updates == 0:
            thetas[0] = self._sampling.mean
        return thetas

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        """Keep the best evaluated θ; the initial mean counts once it is among ``thetas`` (see above)."""
        thetas, rewards = check_samples(thetas, rewards, self.dim)
        old_policy = self.policy
        best = int(np.argmax(rewards))
        if rewards[best] > self.best_reward:
            self.best_reward = float(rewards[best])
            self._policy = Gaussian(thetas[best], self._sampling.cov)
        self.n_updates += 1
        return common_info(self.policy, old_policy, rewards, {}, False)

    def get_state(self) -> StrategyState:
        data, arrays = super().get_state()
        data["best_reward"] = self.best_reward if np.isfinite(self.best_reward) else None
        arrays.update(sampling_mean=self._sampling.mean, sampling_cov=self._sampling.cov)
        return data, arrays

    def set_state(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        super().set_state(data, arrays)
        self._sampling = Gaussian(arrays["sampling_mean"], arrays["sampling_cov"])
        best = data.get("best_reward")
        self.best_reward = -np.inf if best is None else float(best)
