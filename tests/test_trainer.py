"""EpisodicTrainer: rollouts, determinism, env kinds, predict, pluggable strategies, argument checks.

The helpers here (a quadratic task, a cross-entropy-method strategy) are reused by the other trainer
test files: they are real, small, and show that any ask/tell object plugs into the trainer.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import dreps_gym
from dreps_gym import Gaussian
from envs.episodic import BatchInfo, EpisodicEnv
from trainers import DREPS, NDREPS, NREPS, REPS, EpisodicTrainer
from trainers.rollouts import SubprocBatchEvaluator, VecEnvEvaluator
from trainers.strategies import make_strategy
from trainers.strategies.base import Strategy

MULTIMODAL = "dreps_gym/Multimodal2D-v0"


# ---------------------------------------------------------------------------------------------- helpers
class QuadEnv(EpisodicEnv):
    """Reward -||θ - target||², optimum 0 at ``target``; batched like every EpisodicEnv."""

    def __init__(self, dim: int = 2, target: float = 1.5, render_mode: str | None = None) -> None:
        super().__init__(render_mode)
        self.action_space = spaces.Box(-10.0, 10.0, shape=(dim,), dtype=np.float64)
        self.target = target

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        return -np.sum((thetas - self.target) ** 2, axis=1), {
            "dist": np.linalg.norm(thetas - self.target, axis=1)
        }


class UnbatchedQuadEnv(QuadEnv):
    """The same task without the batched path: the trainer must go through a VecEnv."""

    supports_batch = False


class TwoStepEnv(gym.Env):
    """Not episodic: an episode lasts two steps, which the trainer must refuse."""

    def __init__(self) -> None:
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._t += 1
        return np.zeros(1, dtype=np.float32), 0.0, self._t >= 2, False, {}


class CEM(Strategy):
    """Cross-entropy method: refit the Gaussian to the best ``elite_frac`` of each batch."""

    name = "cem"

    def __init__(
        self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, elite_frac: float = 0.2
    ) -> None:
        super().__init__(mean, cov, seed)
        if not 0.0 < elite_frac <= 1.0:
            raise ValueError(f"elite_frac must be in (0, 1], got {elite_frac}")
        self.elite_frac = elite_frac

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        k = max(2, int(self.elite_frac * len(rewards)))
        elite = thetas[np.argsort(rewards)[-k:]]
        self._policy = Gaussian(elite.mean(axis=0), np.cov(elite, rowvar=False) + 1e-9 * np.eye(self.dim))
        self.n_updates += 1
        return {"n_elite": k}


class MinimalStrategy:
    """The bare interface, no base class: ask, tell, mean, cov (random search keeping the best point)."""

    def __init__(self, dim: int, seed: int = 0) -> None:
        self.mean, self.cov = np.zeros(dim), 0.25 * np.eye(dim)
        self._rng = np.random.default_rng(seed)
        self.best = -np.inf

    def ask(self, n: int) -> np.ndarray:
        return self._rng.multivariate_normal(self.mean, self.cov, size=n)

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        k = int(np.argmax(rewards))
        if rewards[k] > self.best:
            self.best, self.mean = float(rewards[k]), thetas[k].copy()
        return {}


def bare_loop(env: gym.Env, name: str, n: int, updates: int, seed: int, **params: Any) -> Strategy:
    """The plain ask/tell loop the trainer must reproduce exactly."""
    strategy = make_strategy(name, np.zeros(2), np.eye(2), seed=seed, **params)
    for _ in range(updates):
        thetas = strategy.ask(n)
        rewards, _ = env.unwrapped.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
    return strategy


# ---------------------------------------------------------------------------------------------- learning
@pytest.mark.parametrize("name", ["reps", "ndreps", "dreps"])
def test_trainer_reproduces_the_bare_ask_tell_loop(name: str) -> None:
    env = gym.make(MULTIMODAL)
    model = EpisodicTrainer(env, strategy=name, n_rollouts=50, seed=3, n_reuse=100)
    assert model.learn(50 * 4) is model
    reference = bare_loop(gym.make(MULTIMODAL), name, 50, 4, seed=3, n_reuse=100)
    np.testing.assert_array_equal(model.strategy.mean, reference.mean)
    np.testing.assert_array_equal(model.strategy.cov, reference.cov)
    assert model.num_timesteps == 200 and model.n_updates == 4


def test_dreps_improves_the_multimodal_task() -> None:
    model = DREPS(MULTIMODAL, n_rollouts=100, seed=0, epsilon=0.5, n_reuse=400)
    start, _ = model.get_env().envs[0].unwrapped.evaluate_batch(model.strategy.mean[None])
    model.learn(100 * 15)
    end, _ = model.get_env().envs[0].unwrapped.evaluate_batch(model.strategy.mean[None])
    assert end[0] > start[0] + 2.0
    assert end[0] > -12.5  # close to an optimum (≈ -10.98)


def test_total_timesteps_runs_whole_batches() -> None:
    model = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=30, seed=0)
    model.learn(31)  # rounds up: a strategy always gets full batches
    assert model.num_timesteps == 60 and model.n_updates == 2


def test_same_seed_same_run_other_seed_other_run() -> None:
    runs = [DREPS(MULTIMODAL, n_rollouts=40, seed=s, n_reuse=80).learn(40 * 4) for s in (7, 7, 8)]
    np.testing.assert_array_equal(runs[0].strategy.mean, runs[1].strategy.mean)
    np.testing.assert_array_equal(runs[0].strategy.cov, runs[1].strategy.cov)
    assert not np.allclose(runs[0].strategy.mean, runs[2].strategy.mean)


def test_env_as_id_env_and_vecenv_give_the_same_run() -> None:
    kwargs: dict[str, Any] = {"strategy": "reps", "n_rollouts": 25, "seed": 1}
    by_id = EpisodicTrainer(MULTIMODAL, **kwargs).learn(100)
    by_env = EpisodicTrainer(gym.make(MULTIMODAL), **kwargs).learn(100)
    by_vec = EpisodicTrainer(DummyVecEnv([lambda: gym.make(MULTIMODAL)]), **kwargs).learn(100)
    for other in (by_env, by_vec):
        np.testing.assert_array_equal(by_id.strategy.mean, other.strategy.mean)


def test_unbatched_env_goes_through_the_vecenv_with_the_same_result() -> None:
    batched = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=20, seed=2)
    unbatched = EpisodicTrainer(UnbatchedQuadEnv(), strategy=CEM, n_rollouts=20, seed=2)
    assert batched._batch_env is not None and unbatched._batch_env is None
    batched.learn(60)
    unbatched.learn(60)
    np.testing.assert_allclose(unbatched.strategy.mean, batched.strategy.mean, rtol=0, atol=1e-12)


def test_two_subprocesses_share_the_batch_through_their_batched_path() -> None:
    parallel = EpisodicTrainer(MULTIMODAL, strategy="reps", n_rollouts=21, seed=4, n_envs=2)
    try:
        assert isinstance(parallel.get_env(), SubprocVecEnv)
        assert isinstance(parallel._rollouts, SubprocBatchEvaluator)
        parallel.learn(42)  # 21 rollouts: 11 + 10 over the two workers
    finally:
        parallel.get_env().close()
    single = EpisodicTrainer(MULTIMODAL, strategy="reps", n_rollouts=21, seed=4).learn(42)
    np.testing.assert_allclose(parallel.strategy.mean, single.strategy.mean, rtol=0, atol=1e-12)


def test_two_subprocesses_step_an_unbatched_env_one_rollout_each() -> None:
    venv = SubprocVecEnv([UnbatchedQuadEnv, UnbatchedQuadEnv])
    parallel = EpisodicTrainer(venv, strategy=CEM, n_rollouts=15, seed=4)
    try:
        assert parallel.n_envs == 2 and isinstance(parallel._rollouts, VecEnvEvaluator)
        assert parallel._batch_env is None
        parallel.learn(45)  # 15 rollouts on 2 envs: the last step is padded
    finally:
        venv.close()
    single = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=15, seed=4).learn(45)
    np.testing.assert_allclose(parallel.strategy.mean, single.strategy.mean, rtol=0, atol=1e-12)
    assert parallel.num_timesteps == 45


def test_non_episodic_env_is_refused() -> None:
    model = EpisodicTrainer(TwoStepEnv(), strategy=CEM, n_rollouts=4, seed=0)
    with pytest.raises(RuntimeError, match="one step is one"):
        model.learn(4)


def test_pluggable_strategy_class_instance_and_bare_object(tmp_path: Path) -> None:
    by_class = EpisodicTrainer(QuadEnv(), strategy=CEM, n_rollouts=50, seed=0, elite_frac=0.1).learn(500)
    assert by_class.strategy.elite_frac == 0.1
    np.testing.assert_allclose(by_class.predict(None, deterministic=True)[0], [1.5, 1.5], atol=1e-2)
    by_instance = EpisodicTrainer(QuadEnv(), strategy=CEM(np.zeros(2), np.eye(2), seed=0), n_rollouts=50)
    by_instance.learn(500)
    np.testing.assert_allclose(by_instance.strategy.mean, [1.5, 1.5], atol=1e-2)
    bare = EpisodicTrainer(QuadEnv(), strategy=MinimalStrategy(2), n_rollouts=20)
    bare.set_logger(configure(str(tmp_path), ["csv"]))  # a custom SB3 logger is kept, as in SB3
    bare.learn(200)
    assert bare.strategy.best > -0.5
    bare.logger.close()
    with open(tmp_path / "progress.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10
    # the strategy reports nothing: the trainer still logs the step size and the entropy
    assert float(rows[-1]["train/entropy"]) == pytest.approx(
        Gaussian(bare.strategy.mean, bare.strategy.cov).entropy()
    )
    assert all(float(r["train/kl"]) >= 0.0 for r in rows) and "train/eta" not in rows[0]


def test_thin_classes_fix_the_strategy() -> None:
    assert REPS(QuadEnv(), n_rollouts=10).strategy.name == "reps"
    assert NDREPS(QuadEnv(), n_rollouts=10).strategy.name == "ndreps"
    assert NREPS is NDREPS
    model = DREPS(QuadEnv(), n_rollouts=10, epsilon=0.3, n_low=2)
    assert model.strategy.name == "dreps" and model.strategy.params["epsilon"] == 0.3
    with pytest.raises(ValueError, match="fixes the strategy"):
        DREPS(QuadEnv(), strategy="reps")


# ---------------------------------------------------------------------------------------------- predict
def test_predict_deterministic_is_the_mean_and_stochastic_a_sample() -> None:
    model = EpisodicTrainer(gym.make(MULTIMODAL), strategy="dreps", n_rollouts=20, seed=0).learn(40)
    obs = np.zeros(1, dtype=np.float32)
    action, state = model.predict(obs, deterministic=True)
    assert state is None and action.shape == (2,)
    np.testing.assert_allclose(action, model.strategy.mean.astype(action.dtype))
    batch, _ = model.predict(np.zeros((5, 1), dtype=np.float32), deterministic=False)
    assert batch.shape == (5, 2) and len(np.unique(batch[:, 0])) == 5
    samples = np.array([model.predict(obs)[0] for _ in range(2000)], dtype=np.float64)
    np.testing.assert_allclose(
        samples.mean(axis=0),
        model.strategy.mean,
        atol=4 * np.sqrt(np.diag(model.strategy.cov)).max() / np.sqrt(2000) + 1e-6,
    )
    np.testing.assert_allclose(np.cov(samples, rowvar=False), model.strategy.cov, rtol=0.15, atol=1e-4)


def test_predict_does_not_perturb_training() -> None:
    quiet = DREPS(MULTIMODAL, n_rollouts=30, seed=5).learn(60)
    quiet.learn(60, reset_num_timesteps=False)
    busy = DREPS(MULTIMODAL, n_rollouts=30, seed=5).learn(60)
    for _ in range(10):
        busy.predict(np.zeros(1))
    busy.learn(60, reset_num_timesteps=False)
    np.testing.assert_array_equal(quiet.strategy.mean, busy.strategy.mean)
    assert busy.num_timesteps == 120


# ---------------------------------------------------------------------------------------------- arguments
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_rollouts": 0}, r"n_rollouts must be an integer in \[1, "),
        ({"n_rollouts": 2.5}, "n_rollouts must be an integer"),
        ({"n_rollouts": True}, "n_rollouts must be an integer"),
        ({"init_std": -1.0}, "init_std must be positive"),
        ({"init_std": [1.0, 2.0, 3.0]}, "init_std must be positive"),
        ({"init_std": "wide"}, "init_std must be a positive"),
        ({"init_mean": [0.0, 0.0, 0.0]}, "init_mean must be a finite vector of length 2"),
        ({"init_mean": [np.nan, 0.0]}, "init_mean must be a finite vector"),
        ({"seed": -3}, "seed must be an integer >= 0"),
        ({"verbose": -1}, "verbose must be"),
        ({"n_envs": 0}, "n_envs must be"),
        ({"n_envs": 2}, "n_envs > 1 needs an env id"),
        ({"strategy": "sgd"}, "unknown strategy 'sgd'; available"),
        (
            {"strategy": "dreps", "epsilonn": 0.5},
            r"unknown parameter\(s\) \['epsilonn'\] for strategy 'dreps'",
        ),
        ({"strategy": "dreps", "epsilon": -0.5}, "epsilon"),
        ({"strategy": MinimalStrategy(3)}, "strategy has dimension 3 but the env needs 2"),
        ({"strategy": MinimalStrategy(2), "epsilon": 0.5}, "cannot be applied to a strategy instance"),
        ({"tensorboard_log": 3}, "tensorboard_log must be a folder path"),
    ],
)
def test_bad_constructor_arguments_get_clear_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        EpisodicTrainer(QuadEnv(), **kwargs)


@pytest.mark.parametrize("strategy", [42, int, 2.5, ["reps"], object()])
def test_wrong_strategy_types_are_type_errors_naming_strategy(strategy: Any) -> None:
    with pytest.raises(TypeError, match="strategy"):
        EpisodicTrainer(QuadEnv(), strategy=strategy)


def test_bad_envs_get_clear_errors() -> None:
    with pytest.raises(ValueError, match=r"must be an id string, a gymnasium\.Env or an SB3 VecEnv"):
        EpisodicTrainer(object())
    with pytest.raises(ValueError, match="1-D Box action space"):
        EpisodicTrainer(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="pass init_mean"):
        EpisodicTrainer(None)
    with pytest.raises(ValueError, match="n_envs=3 but the VecEnv has 1"):
        EpisodicTrainer(DummyVecEnv([QuadEnv]), n_envs=3)
    model = EpisodicTrainer(None, strategy="reps", init_mean=[0.0, 0.0])
    with pytest.raises(ValueError, match="has no env"):
        model.learn(10)
    with pytest.raises(ValueError, match="3 parameters but the policy has 2"):
        model.set_env(QuadEnv(dim=3))
    with pytest.raises(ValueError, match="total_timesteps must be an integer >= 1"):
        EpisodicTrainer(QuadEnv()).learn(0)


# ---------------------------------------------------------------------------------------------- imports
def test_strategies_and_cli_import_without_torch_or_sb3() -> None:
    code = (
        "import sys, dreps_gym, trainers.cli, dreps_gym.__main__, trainers, trainers.experiments.config;"
        "from trainers.strategies import make_strategy;"
        "trainers.experiments.config.load_config('configs/multimodal2d.yaml');"
        "heavy = [m for m in ('torch', 'stable_baselines3', 'pybullet') if m in sys.modules];"
        "assert not heavy, heavy"
    )
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=root
    )
    assert result.returncode == 0, result.stderr
    assert "EpisodicTrainer" in dir(__import__("trainers"))
    assert dreps_gym.__version__


def test_help_lists_the_parameters_a_user_sets() -> None:
    """``help(DREPS)`` showed only ``DREPS(env, n_rollouts=20, **kwargs)``."""
    import inspect
    import pydoc

    from trainers import NDREPS, REPS
    from trainers.strategies import STRATEGIES

    for trainer, name in ((REPS, "reps"), (NDREPS, "ndreps"), (DREPS, "dreps")):
        parameters = inspect.signature(trainer).parameters
        assert {"env", "n_rollouts", "seed", "tensorboard_log", "rollout_timeout"} <= set(parameters)
        assert set(STRATEGIES[name].defaults) <= set(parameters)
        assert "strategy" not in parameters
        text = pydoc.render_doc(trainer)
        assert "epsilon" in text and "n_reuse" in text
    assert inspect.signature(DREPS).parameters["n_high"].default == STRATEGIES["dreps"].defaults["n_high"]
    model = DREPS("dreps_gym/Multimodal2D-v0", n_rollouts=10, n_high=0, seed=0)
    assert model.strategy.params["n_high"] == 0
