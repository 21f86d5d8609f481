"""Where a batch's rollouts run (``rollout_backend``): the same seed gives the same numbers on each, a dead
Ray actor is replaced and its chunk run again once, a second death is a clear error."""

from __future__ import annotations

import numpy as np
import pytest

from trainers.trainer import EpisodicTrainer

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def ray_cluster():
    """One local Ray for the module (starting one costs seconds)."""
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    if started:
        ray.shutdown()


def _two_updates(backend: str, env_id: str = "dreps_gym/Pendulum-linear-v0", **kwargs: object) -> dict:
    """Every number two DREPS updates produce: the batches' rewards, the policy and the normaliser."""
    from stable_baselines3.common.callbacks import BaseCallback

    rewards: list[np.ndarray] = []

    class Rewards(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            rewards.append(np.array(self.locals["rewards"]))

    model = EpisodicTrainer(
        env_id, strategy="dreps", n_rollouts=10, seed=7, n_reuse=30, rollout_backend=backend, **kwargs
    )
    try:
        model.learn(20, callback=Rewards())
        env = model._batch_env.unwrapped if model._batch_env is not None else None  # None: sub-processes
        normalizer = env.get_normalizer_state() if hasattr(env, "get_normalizer_state") else {}
        return {
            "rewards": np.concatenate(rewards),
            "mean": model.strategy.mean.copy(),
            "cov": model.strategy.cov.copy(),
            "policy_mean_reward": np.array(model.last_policy_mean_reward),
            **{f"normalizer.{k}": np.asarray(v) for k, v in normalizer.items()},
        }
    finally:
        model.env.close()


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_allclose(b[key], a[key], rtol=0, atol=1e-12, err_msg=key)


def test_local_and_ray_give_the_same_numbers_on_pendulum(ray_cluster) -> None:
    local = _two_updates("local")
    assert len(local["rewards"]) == 20
    _assert_same(local, _two_updates("ray", rollout_workers=2))


def test_local_and_vector_give_the_same_numbers_on_pendulum() -> None:
    _assert_same(_two_updates("local"), _two_updates("vector", rollout_workers=2))


def test_a_project_task_on_ray_actors_or_sub_processes_gives_the_same_numbers(ray_cluster) -> None:
    env_id = "dreps_gym/Multimodal2D-v0"
    local = _two_updates("local", env_id)
    _assert_same(local, _two_updates("ray", env_id, rollout_workers=2))
    _assert_same(local, _two_updates("vector", env_id, rollout_workers=2))


def _actors(n: int = 2):
    from trainers.remote import RayActors

    return RayActors(n, "dreps_gym/Multimodal2D-v0", {}, seed=0)


def test_a_dead_actor_is_replaced_and_its_chunk_run_again(ray_cluster) -> None:
    actors = _actors()
    chunks = [np.full((3, 2), float(k)) for k in range(6)]
    expected = [np.asarray(ray.get(actors.actors[0].evaluate_batch.remote(c))[0]) for c in chunks]
    ray.kill(actors.actors[0])
    results = actors.map("evaluate_batch", chunks)
    for (rewards, _), want in zip(results, expected, strict=True):
        np.testing.assert_array_equal(rewards, want)
    assert len(actors.actors) == 2
    actors.close()


def test_a_chunk_whose_worker_dies_twice_is_a_clear_error(ray_cluster, monkeypatch) -> None:
    from trainers.remote import RayActors

    actors = _actors(1)
    start = RayActors._start

    def start_dead(self: RayActors):
        actor = start(self)
        ray.kill(actor)  # every replacement dies as well
        return actor

    monkeypatch.setattr(RayActors, "_start", start_dead)
    ray.kill(actors.actors[0])
    with pytest.raises(RuntimeError, match="died twice running chunk 0 of 1"):
        actors.map("evaluate_batch", [np.zeros((2, 2))])


def test_an_error_raised_by_the_env_is_not_retried(ray_cluster) -> None:
    actors = _actors(1)
    with pytest.raises(ValueError, match="2"):
        actors.map("evaluate_batch", [np.zeros((2, 3))])  # wrong dimension: the env's own ValueError
    actors.close()


def test_backend_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="rollout_backend must be one of local, vector, ray"):
        EpisodicTrainer("dreps_gym/Multimodal2D-v0", rollout_backend="cluster")
    with pytest.raises(ValueError, match="rollout_workers must be an integer >= 1"):
        EpisodicTrainer("dreps_gym/Multimodal2D-v0", rollout_backend="ray", rollout_workers=0)
    with pytest.raises(ValueError, match="both spread rollouts"):
        EpisodicTrainer("dreps_gym/Multimodal2D-v0", n_envs=2, rollout_backend="vector")


def test_a_model_file_keeps_its_backend(tmp_path) -> None:
    model = EpisodicTrainer(None, init_mean=np.zeros(2), rollout_backend="vector", rollout_workers=3)
    model.save(tmp_path / "m.zip")
    loaded = EpisodicTrainer.load(tmp_path / "m.zip")
    assert (loaded.rollout_backend, loaded.rollout_workers) == ("vector", 3)
    assert EpisodicTrainer.load(tmp_path / "m.zip", rollout_backend="local").rollout_backend == "local"


def test_more_workers_than_the_cluster_has_cpus_is_refused(ray_cluster) -> None:
    with pytest.raises(ValueError, match="rollout_workers=64 but the Ray cluster has 2 CPUs"):
        _actors(64)


def test_an_actor_that_cannot_start_is_a_clear_error(ray_cluster, monkeypatch) -> None:
    import trainers.remote as remote

    monkeypatch.setattr(remote, "START_TIMEOUT", 3.0)
    holders = _actors(2)  # both CPUs taken
    try:
        with pytest.raises(RuntimeError, match="did not start within 3 s: no free CPU"):
            _actors(1)
    finally:
        holders.close()
