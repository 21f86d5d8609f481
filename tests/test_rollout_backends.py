"""Where a batch's rollouts run (``rollout_backend``): the same seed gives the same numbers on each, a dead
Ray actor is replaced and its chunk run again once, a second death is a clear error."""

from __future__ import annotations

import time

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


def _kill(actor) -> None:
    """Kill an actor and wait until it is dead: ``ray.kill`` is asynchronous, and a call that reaches a
    ready actor before the kill does would still run (the run's actors are ready before first use)."""
    from ray.exceptions import RayActorError

    ray.kill(actor)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            ray.get(actor.pid.remote(), timeout=10)
        except RayActorError:
            return
        time.sleep(0.05)
    raise AssertionError("the killed actor still answers after 60 s")


def test_a_dead_actor_is_replaced_and_its_chunk_run_again(ray_cluster) -> None:
    actors = _actors()
    chunks = [np.full((3, 2), float(k)) for k in range(6)]
    expected = [np.asarray(ray.get(actors.actors[0].evaluate_batch.remote(c))[0]) for c in chunks]
    _kill(actors.actors[0])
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
        _kill(actor)  # every replacement dies as well
        return actor

    monkeypatch.setattr(RayActors, "_start", start_dead)
    _kill(actors.actors[0])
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

    holders = _actors(2)  # both CPUs taken, with the usual start timeout (a loaded machine is slow)
    monkeypatch.setattr(remote, "START_TIMEOUT", 3.0)
    try:
        with pytest.raises(RuntimeError, match="did not start within 3 s: no free CPU"):
            _actors(1)
    finally:
        holders.close()


def _driver_only_env() -> type:
    """An env class that exists only in this process (defined in a function, so no actor can import
    it; Ray ships it by value): a step at action >= 0.5 never returns, any other step rewards 0."""
    import time

    import gymnasium as gym
    from gymnasium import spaces

    class Sleepy(gym.Env):
        observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(1), {}

        def step(self, action):
            while float(action[0]) >= 0.5:
                time.sleep(60)
            return np.zeros(1), 0.0, False, False, {}

    return Sleepy


def test_a_driver_only_id_runs_on_the_actors_and_a_hung_one_times_out_twice(ray_cluster) -> None:
    """The id is registered in this process only (it failed in the actors with a bare ActorDiedError);
    a θ whose episode never ends blocked ``ray.wait`` for ever. Now the actor is killed and replaced,
    the chunk run once more, and the second time out names the env and the θ."""
    import gymnasium as gym

    from envs.wrappers import EpisodicWrapper
    from trainers.remote import RayJobRunner

    gym.register(id="test/RaySleepy-v0", entry_point=_driver_only_env(), max_episode_steps=5)
    env = EpisodicWrapper("test/RaySleepy-v0", policy="rbf", n_basis=2)
    env.job_runner = RayJobRunner(env, 1, seed=0, timeout=2.0)
    env.attach(env.job_runner)
    try:
        env.reset(seed=0)
        thetas = np.zeros((4, env.param_dim))
        assert np.all(env.evaluate_batch(thetas)[0] == 0.0)
        thetas[1] = 0.7
        with pytest.raises(
            TimeoutError,
            match=r"test/RaySleepy-v0: a Ray rollout worker ran θ #1 \(chunk 1 of 4\) for more than 2 s per "
            r"θ \(rollout_timeout\), twice",
        ):
            env.evaluate_batch(thetas)
    finally:
        env.close()
        gym.registry.pop("test/RaySleepy-v0")


def test_an_entry_point_the_actors_cannot_import_is_one_clear_error(
    ray_cluster, tmp_path, monkeypatch
) -> None:
    import gymnasium as gym

    from trainers.remote import RayActors

    (tmp_path / "driver_path_only.py").write_text(
        "from envs.multimodal import MultimodalEnv\n\nclass Env(MultimodalEnv):\n    pass\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))  # on this process's path, not on the actors'
    import driver_path_only

    gym.register(id="test/DriverPathOnly-v0", entry_point=driver_path_only.Env)
    try:
        with pytest.raises(
            RuntimeError,
            match=r"could not make test/DriverPathOnly-v0: ModuleNotFoundError: No module named "
            "'driver_path_only'",
        ):
            RayActors(1, gym.spec("test/DriverPathOnly-v0"), {}, seed=0)
    finally:
        gym.registry.pop("test/DriverPathOnly-v0")


OWN_RAY = """
import time

import ray
import psutil  # Ray's own copy, importable once ray is

from trainers import remote


def alive(processes):
    count = 0
    for process in processes:
        try:
            count += process.is_running() and process.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            pass
    return count


actors = remote.RayActors(1, "dreps_gym/Multimodal2D-v0", {}, seed=0)
tree = list(remote._OWN_RAY["tree"].values())
actors.close()
time.sleep(5)
print("closed", ray.is_initialized(), len(tree) >= 4, alive(tree))
actors = remote.RayActors(1, "dreps_gym/Multimodal2D-v0", {}, seed=0)
remote._remember_ray_processes()
tree = list(remote._OWN_RAY["tree"].values())
remote.kill_own_ray()  # what a second Ctrl-C does before os._exit
time.sleep(5)
print("killed", len(tree) >= 4, alive(tree))
"""


def test_a_ray_started_here_is_shut_down_with_its_last_user_or_killed_whole() -> None:
    """After a Ctrl-C, two Ray agents were still alive 30 s later: nothing shut down the Ray that
    ``RayActors`` had started, and a second Ctrl-C (``os._exit``) orphaned the raylet's agents."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = {key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    done = subprocess.run(
        [sys.executable, "-c", OWN_RAY], capture_output=True, text=True, timeout=300, env=env
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.splitlines()[:2] == ["closed False True 0", "killed True 0"], done.stdout
