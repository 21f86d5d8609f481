"""Environment reliability and the N-D eq. 12 family: bad constructor arguments, empty batches, use after
close, K equal optima in D dimensions, motion frames, reward thresholds of the specs."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import faulty_envs
import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError

import dreps_gym  # noqa: F401  (registers the ids)
from envs.episodic import EpisodicEnv
from envs.multimodal import MultimodalEnv, default_optima, multimodal_reward
from envs.wam.bottles import WamBottlesEnv
from envs.wam.circle import WamCircleEnv
from envs.wam.geometry import BottleLayout

ENV_FACTORIES: dict[str, Callable[[], EpisodicEnv]] = {
    "multimodal": MultimodalEnv,
    "bottles-kinematic": lambda: WamBottlesEnv(backend="kinematic"),
    "bottles-pybullet": lambda: WamBottlesEnv(backend="pybullet"),
    "circle": WamCircleEnv,
}


# ---------------------------------------------------------------------------- item 8: arguments
@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"along_scale": np.inf}, ValueError, "along_scale"),
        ({"lateral_scale": 1e308}, ValueError, "lateral_scale"),
        ({"lateral_scale": -0.1}, ValueError, "lateral_scale"),
        ({"along_scale": "a"}, TypeError, "along_scale"),
        ({"action_bound": 0.0}, ValueError, "action_bound"),
        ({"action_bound": None}, TypeError, "action_bound"),
        ({"motion_time": 1.234}, ValueError, "motion_time"),
        ({"motion_time": np.nan}, ValueError, "motion_time"),
        ({"settle_time": -1.0}, ValueError, "settle_time"),
        ({"physics_time_step": 0.003}, ValueError, "physics_time_step"),
        ({"info_paths": "yes"}, TypeError, "info_paths"),
        ({"reward": "paper15"}, ValueError, "reward"),
        ({"backend": ["kinematic"]}, ValueError, "backend"),
        ({"layout": 3}, TypeError, "layout"),
        ({"layout": {"bottle_radius": -1}}, ValueError, "bottle_radius"),
        ({"layout": {"reach": (0.8, 0.3)}}, ValueError, "reach"),
        ({"layout": {"start": (0.5, 0.35)}}, ValueError, "start and goal"),
        ({"layout": {"goal": (0.5, np.nan)}}, ValueError, "goal"),
        ({"layout": {"goal": (2.0, 0.0)}}, ValueError, "reach"),
        ({"layout": {"start": (-0.5, 0.1)}}, ValueError, "start"),
        ({"layout": {"bottle_fractions": (0.5, 1.0)}}, ValueError, "bottle_fractions"),
        ({"layout": {"bottle_fractions": (0.5, 0.5)}}, ValueError, "bottle_fractions"),
        ({"layout": {"bottle_fractions": "ab"}}, TypeError, "bottle_fractions"),
        ({"layout": {"tool_height": 0.3}}, ValueError, "tool_height"),
        ({"layout": {"table_size": (1.0, 1.0)}}, ValueError, "table_size"),
        ({"layout": {"colour": "red"}}, ValueError, "colour"),
    ],
)
def test_bottles_refuses_bad_arguments(kwargs: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name):
        WamBottlesEnv(backend=kwargs.pop("backend", "kinematic"), **kwargs)


def test_layout_is_checked_however_it_is_made() -> None:
    with pytest.raises(ValueError, match="bottle_mass"):
        BottleLayout(bottle_mass=0.0)
    assert WamBottlesEnv(
        backend="kinematic", layout={"bottle_fractions": [0.42, 0.58]}
    ).layout.bottle_fractions == (
        0.42,
        0.58,
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"wrist_scale": "a"}, TypeError, "wrist_scale"),
        ({"wrist_scale": np.inf}, ValueError, "wrist_scale"),
        ({"joint_scale": 1e308}, ValueError, "joint_scale"),
        ({"acceleration_weight": -1.0}, ValueError, "acceleration_weight"),
        ({"action_bound": np.nan}, ValueError, "action_bound"),
        ({"demo_seed": 1.5}, TypeError, "demo_seed"),
        ({"demo_seed": -1}, ValueError, "demo_seed"),
        ({"info_paths": 1}, TypeError, "info_paths"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
    ],
)
def test_circle_refuses_bad_arguments(kwargs: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name):
        WamCircleEnv(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"dim": 0}, ValueError, "dim"),
        ({"dim": 1}, ValueError, "dim"),
        ({"dim": 2.7}, TypeError, "dim"),
        ({"dim": "3"}, TypeError, "dim"),
        ({"n_optima": 0}, ValueError, "n_optima"),
        ({"n_optima": 3.0}, TypeError, "n_optima"),
        ({"radius": -1.0}, ValueError, "radius"),
        ({"radius": 50.0}, ValueError, "radius"),
        ({"psi": [[1.0], [2.0]]}, ValueError, "psi"),
        ({"psi": [["a", "b"]]}, TypeError, "psi"),
        ({"psi": [[np.nan, 0.0]]}, ValueError, "psi"),
    ],
)
def test_multimodal_refuses_bad_arguments(kwargs: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name):
        MultimodalEnv(**kwargs)


def test_bad_action_types_name_the_action() -> None:
    with pytest.raises(ValueError, match="action"):
        MultimodalEnv().evaluate_batch([["a", "b"]])


# ---------------------------------------------------------------------------- item 9: empty batches
@pytest.mark.parametrize("kind", list(ENV_FACTORIES))
def test_empty_batch_returns_empty_arrays_with_the_usual_keys(kind: str) -> None:
    env = ENV_FACTORIES[kind]()
    try:
        rng = np.random.default_rng(0)
        thetas = rng.normal(size=(2, env.param_dim))
        empty_rewards, empty_info = env.evaluate_batch(np.zeros((0, env.param_dim)))
        _, info = env.evaluate_batch(thetas)
        assert empty_rewards.shape == (0,) and empty_rewards.dtype == np.float64
        assert set(empty_info) == set(info)
        for key, value in info.items():
            value = np.asarray(value)
            assert empty_info[key].shape == (0, *value.shape[1:]), key
            assert empty_info[key].dtype == value.dtype, key
        # the empty batch (and its probe) changed nothing the env reports afterwards
        again, _ = env.evaluate_batch(np.zeros((0, env.param_dim)))
        assert again.shape == (0,)
        np.testing.assert_array_equal(
            env._last_batch, np.clip(thetas, env.action_space.low, env.action_space.high)
        )
    finally:
        env.close()


def test_empty_batch_probe_does_not_change_the_rendered_path() -> None:
    env = WamBottlesEnv(backend="kinematic", render_mode="rgb_array")
    before = env.render()
    env.evaluate_batch(np.zeros((0, 20)))
    np.testing.assert_array_equal(env.render(), before)
    assert env._last_paths is None


# ---------------------------------------------------------------------------- item 10: after close
@pytest.mark.parametrize("kind", list(ENV_FACTORIES))
def test_use_after_close_raises_and_never_reopens(kind: str) -> None:
    env = ENV_FACTORIES[kind]()
    env.render_mode = "rgb_array"
    env.reset(seed=0)
    env.close()
    env.close()  # twice is fine
    assert env.closed
    theta = np.zeros(env.param_dim)
    calls = {
        "step": lambda: env.step(theta),
        "evaluate_batch": lambda: env.evaluate_batch(theta[None]),
        "render": env.render,
        "reset": env.reset,
    }
    if hasattr(env, "render_trajectory"):
        calls["render_trajectory"] = lambda: env.render_trajectory(theta)
    for name, call in calls.items():
        with pytest.raises(ClosedEnvironmentError, match=name):
            call()
    assert getattr(env, "_sim", None) is None


def test_gym_make_close_then_render_raises() -> None:
    env = gym.make("dreps_gym/WamCircle-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    env.close()
    with pytest.raises(ClosedEnvironmentError):
        env.unwrapped.render()
    assert env.unwrapped._sim is None


# ---------------------------------------------------------------------------- the N-D family
def test_default_2d_triangle_is_unchanged() -> None:
    angles = np.radians([90.0, 210.0, 330.0])
    expected = 1.5 * np.column_stack([np.cos(angles), np.sin(angles)])
    np.testing.assert_array_equal(default_optima(), expected)
    assert MultimodalEnv().optimum_reward == pytest.approx(-10.980762113533158, abs=1e-12)


@pytest.mark.parametrize("dim", [2, 5, 10, 20])
@pytest.mark.parametrize("n_optima", [2, 3, 5])
def test_every_optimum_has_the_same_reward_and_is_a_local_maximum(dim: int, n_optima: int) -> None:
    env = MultimodalEnv(dim=dim, n_optima=n_optima)
    psi = env.psi
    assert psi.shape == (n_optima, dim)
    np.testing.assert_allclose(np.linalg.norm(psi, axis=1), 1.5)
    at_optima = multimodal_reward(psi, psi)
    np.testing.assert_allclose(at_optima, env.optimum_reward, rtol=0, atol=1e-12)
    rng = np.random.default_rng(dim * 10 + n_optima)
    for optimum in psi:
        directions = rng.normal(size=(500, dim))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        for step in (1e-3, 0.1):
            assert np.all(multimodal_reward(optimum + step * directions, psi) < env.optimum_reward)
    # and nothing sampled around the optima beats them
    around = rng.normal(scale=2.0, size=(5000, dim))
    assert multimodal_reward(around, psi).max() < env.optimum_reward


def test_simplex_optima_are_equidistant() -> None:
    psi = default_optima(dim=5, n_optima=5)
    gaps = np.linalg.norm(psi[:, None] - psi[None], axis=2)[np.triu_indices(5, 1)]
    np.testing.assert_allclose(gaps, gaps[0])
    np.testing.assert_allclose(psi.mean(axis=0), 0.0, atol=1e-15)
    assert np.all(psi[:, 4:] == 0.0)


def test_registered_env_takes_dim_and_n_optima() -> None:
    env = gym.make("dreps_gym/Multimodal2D-v0", dim=10, n_optima=5)
    assert env.action_space.shape == (10,)
    assert env.unwrapped.optimum_reward == pytest.approx(
        float(multimodal_reward(env.unwrapped.psi, env.unwrapped.psi)[0])
    )


def test_specs_carry_reward_thresholds() -> None:
    assert gym.spec("dreps_gym/Multimodal2D-v0").reward_threshold == pytest.approx(
        1.05 * -10.980762, abs=5e-3
    )
    assert gym.spec("dreps_gym/WamBottles-v0").reward_threshold == -1.0
    assert gym.spec("dreps_gym/WamCircle-v0").reward_threshold is None


# ---------------------------------------------------------------------------- rendering
def test_render_draws_the_clusters_of_the_last_update() -> None:
    env = MultimodalEnv(render_mode="rgb_array")
    env.evaluate_batch(np.random.default_rng(0).normal(size=(20, 2)))
    env.set_render_policy(np.zeros(2), np.eye(2), clusters_low=[(np.array([1.0, 1.0]), 0.1 * np.eye(2))])
    frame = env.render()
    assert (frame == [230, 40, 230]).all(axis=2).sum() > 20
    low, high = env.render_clusters()
    assert len(low) == 1 and high == []


@pytest.mark.parametrize("kind", ["bottles-kinematic", "bottles-pybullet", "circle"])
def test_render_trajectory_shows_motion(kind: str) -> None:
    env = ENV_FACTORIES[kind]()
    try:
        theta = np.random.default_rng(3).normal(size=env.param_dim)
        frames = env.render_trajectory(theta, n_frames=4, width=48, height=32)
        assert len(frames) == 4 and all(f.shape == (32, 48, 3) and f.dtype == np.uint8 for f in frames)
        assert len({f.tobytes() for f in frames}) == 4
        with pytest.raises(ValueError, match="n_frames"):
            env.render_trajectory(theta, n_frames=1)
        with pytest.raises(ValueError, match="one parameter vector"):
            env.render_trajectory(np.zeros((2, env.param_dim)))
    finally:
        env.close()


def test_pybullet_frames_come_from_the_same_rollout_as_step() -> None:
    env = WamBottlesEnv(backend="pybullet")
    try:
        theta = np.zeros(20)
        reward_before = env.step(theta)[1]
        env.render_trajectory(theta, n_frames=2, width=32, height=24)
        assert env.step(theta)[1] == reward_before
    finally:
        env.close()


def test_bottle_modules_import_one_way() -> None:
    """sim and geometry never import the env module: bottles → sim → geometry."""
    import ast
    from pathlib import Path

    import envs.wam

    folder = Path(envs.wam.__file__).parent
    for name in ("sim.py", "geometry.py"):
        tree = ast.parse((folder / name).read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        imported |= {
            alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names
        }
        assert "envs.wam.bottles" not in imported, name


def test_a_task_without_motion_says_so() -> None:
    with pytest.raises(NotImplementedError, match="MultimodalEnv"):
        MultimodalEnv().render_trajectory(np.zeros(2))


# ------------------------------------------------------------------------------------- huge observations
class _HugeObservationEnv(gym.Env[np.ndarray, np.ndarray]):
    """Observations of order ``scale`` in an unbounded Box; the reward is finite whatever θ is."""

    observation_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
    action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)

    def __init__(self, scale: float = 1e200) -> None:
        self.scale = scale

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return self.scale * self.np_random.normal(size=2), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        observation = self.scale * self.np_random.normal(size=2)
        return observation, -float(np.sum(np.square(action))), False, False, {}


@pytest.mark.parametrize("scale", [1e200, 1e300, 3e307])
def test_huge_finite_observations_are_normalised_without_overflow(scale: float) -> None:
    """Chan's merge squared the mean difference: 1e200 observations gave a NaN policy input, reported
    as the env's "non-finite return nan". The statistics are kept in power-of-two units now."""
    from envs.wrappers import EpisodicWrapper

    env = EpisodicWrapper(_HugeObservationEnv(scale), policy="linear", max_episode_steps=5)
    env.reset(seed=0)
    thetas = np.random.default_rng(0).normal(size=(4, env.param_dim))
    for _ in range(3):
        rewards, _ = env.evaluate_batch(thetas)
        assert np.all(np.isfinite(rewards))
    mean, std = env.observation_scale()
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > scale / 100)
    restored = EpisodicWrapper(_HugeObservationEnv(scale), policy="linear", max_episode_steps=5)
    restored.set_normalizer_state(env.get_normalizer_state())
    np.testing.assert_array_equal(restored.observation_scale()[1], std)


def test_ordinary_observations_give_the_plain_formulas_bit_for_bit() -> None:
    """Below 2^400 the units stay 1: the merged statistics equal the textbook ones exactly."""
    from envs.normalizer import RunningNormalizer, observation_statistics

    rng = np.random.default_rng(3)
    batches = [rng.normal(loc=5.0, scale=3.0, size=(n, 3)) for n in (7, 1, 12)]
    normalizer = RunningNormalizer(3)
    for batch in batches:
        normalizer.merge(*observation_statistics(batch))
    assert np.all(normalizer.unit == 1.0)
    count, mean, m2 = 0.0, np.zeros(3), np.zeros(3)
    for batch in batches:  # Chan et al.'s merge written out, as before the units existed
        n, m = float(len(batch)), batch.mean(axis=0)
        delta, total = m - mean, count + n
        mean, m2 = (
            mean + delta * (n / total),
            m2 + ((batch - m) ** 2).sum(axis=0) + delta**2 * (count * n / total),
        )
        count = total
    np.testing.assert_array_equal(normalizer.mean, mean)
    np.testing.assert_array_equal(normalizer.m2, m2)


def test_a_non_finite_observation_is_named_not_the_return() -> None:
    from envs.wrappers import EpisodicWrapper

    env = EpisodicWrapper(_HugeObservationEnv(np.inf), policy="linear", max_episode_steps=5)
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="returned a non-finite observation"):
        env.evaluate_batch(np.zeros((1, env.param_dim)))


# ---------------------------------------------------------------------------------------------- dead workers
def test_a_dead_vector_env_worker_is_named_with_its_exit_code_and_theta() -> None:
    """A bare EOFError before; now which worker, its exit code and the first θ it was evaluating."""
    from envs.wrappers import EpisodicWrapper

    env = EpisodicWrapper(
        faulty_envs.register("test/Dying-v0"),
        policy="rbf",
        n_basis=2,
        vectorization_mode="async",
        num_workers=2,
    )
    try:
        env.reset(seed=0)
        thetas = np.zeros((4, env.param_dim))
        assert np.all(env.evaluate_batch(thetas)[0] == 0.0)
        thetas[2] = 100.0  # row 2: worker 1's first row (each worker takes a contiguous half)
        with pytest.raises(
            RuntimeError, match=r"rollout worker 1 died \(exit code 3\) while evaluating θ #2"
        ):
            env.evaluate_batch(thetas)
        assert np.all(env.evaluate_batch(np.zeros((4, env.param_dim)))[0] == 0.0)  # a fresh vector env
    finally:
        env.close()


def _faulty_wrapper(**kwargs: object):
    from envs.wrappers import EpisodicWrapper

    options = {"policy": "rbf", "n_basis": 2, "vectorization_mode": "async", "num_workers": 2, **kwargs}
    env = EpisodicWrapper(faulty_envs.register("test/Faulty-v0"), **options)
    env.reset(seed=0)
    return env


def test_a_dead_worker_is_named_with_the_theta_it_was_running_not_its_first() -> None:
    """Worker 1 takes rows 2 and 3; it dies on row 3. The message used to name row 2, its share's first."""
    env = _faulty_wrapper()
    try:
        thetas = np.zeros((4, env.param_dim))
        thetas[3] = 100.0
        with pytest.raises(
            RuntimeError, match=r"test/Faulty-v0: rollout worker 1 died \(exit code 3\) .* θ #3$"
        ):
            env.evaluate_batch(thetas)
    finally:
        env.close()


@pytest.mark.parametrize(("value", "error"), [(-100.0, "the env broke"), (-0.7, "non-finite return")])
def test_after_an_env_error_in_a_worker_the_next_batch_gets_fresh_workers(value: float, error: str) -> None:
    """An env that raised (or returned NaN) in a worker left the vector env with a closed pipe: every
    later batch failed with "'NoneType' object has no attribute 'send'"."""
    env = _faulty_wrapper()
    try:
        thetas = np.zeros((4, env.param_dim))
        thetas[1] = value
        with pytest.raises(RuntimeError, match=error):
            env.evaluate_batch(thetas)
        for _ in range(2):
            assert np.all(env.evaluate_batch(np.zeros((4, env.param_dim)))[0] == 0.0)
    finally:
        env.close()


def test_a_hanging_worker_times_out_naming_the_env_and_theta_and_is_stopped() -> None:
    """An env whose step never returns blocked ``AsyncVectorEnv.call`` for ever."""
    env = _faulty_wrapper(rollout_timeout=2.0)
    try:
        thetas = np.zeros((4, env.param_dim))
        thetas[3] = 0.7
        processes = list(env._vector().processes)
        started = time.monotonic()
        with pytest.raises(
            TimeoutError,
            match=r"test/Faulty-v0: rollout worker 1 ran θ #3 for more than 2 s \(rollout_timeout\)",
        ):
            env.evaluate_batch(thetas)
        assert time.monotonic() - started < 10
        assert not any(p.is_alive() for p in processes)
        assert np.all(env.evaluate_batch(np.zeros((4, env.param_dim)))[0] == 0.0)
    finally:
        env.close()


def test_worker_count_timeout_and_dimension_are_bounded() -> None:
    """10**6 workers ended in "Too many open files"; 100,000 observations gave D = 100,001 and a trainer
    that died allocating a 74.5 GiB covariance."""
    from envs.wrappers import EpisodicWrapper

    with pytest.raises(ValueError, match=r"num_workers must be an integer in \[1, 128\]"):
        EpisodicWrapper("Pendulum-v1", vectorization_mode="async", num_workers=129)
    for bad in (0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="rollout_timeout"):
            EpisodicWrapper("Pendulum-v1", rollout_timeout=bad)
    wide = _HugeObservationEnv(1.0)
    wide.observation_space = spaces.Box(-np.inf, np.inf, shape=(100_000,), dtype=np.float64)
    with pytest.raises(
        ValueError,
        match=r"D = 100,001 parameters \(observation length 100,000, action length 1\); at most 10,000",
    ):
        EpisodicWrapper(wide, max_episode_steps=5)


# ---------------------------------------------------------------------------------------------- make / close
WAM_CYCLES = """
import os, sys
import gymnasium as gym
import numpy as np
import dreps_gym

def fds():
    return len(os.listdir("/proc/self/fd"))

def rss():
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmRSS"))

def cycle():
    env = gym.make("dreps_gym/WamBottles-v0", backend="pybullet")
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    env.close()

def settled(n):
    # The least RSS over the last few cycles: a leak raises it, one transient allocation
    # (seen as a 29 MB spike in a single cycle that is gone by the next) does not.
    readings = []
    for _ in range(n):
        cycle()
        readings.append(rss())
    return fds(), min(readings[-5:])

warm, cycles = int(sys.argv[1]), int(sys.argv[2])
before = settled(warm)
after = settled(cycles)
print(*before, *after)
"""


def test_wam_make_close_cycles_keep_descriptors_and_memory_flat() -> None:
    """Each make/step/close of the PyBullet task connects and disconnects a physics server: nothing may
    stay behind. In a fresh process (a clean RSS signal): 10 warm-up cycles, then 50 more, each side
    read as the least RSS over its last 5 cycles.
    ``python -c "$WAM_CYCLES" 10 500`` gives the 500-cycle figure."""
    pytest.importorskip("pybullet")
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-c", WAM_CYCLES, "10", "50"], capture_output=True, text=True, env=env, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    fds_before, rss_before, fds_after, rss_after = map(int, done.stdout.split())
    assert fds_after == fds_before
    assert abs(rss_after - rss_before) <= 0.05 * rss_before, (rss_before, rss_after)


def test_an_in_process_rollout_that_hangs_times_out_too() -> None:
    """The local backend blocked for ever in the env's step; now the main thread's timer stops it, and
    the next batch runs as usual (the previous SIGALRM handler is back)."""
    import signal

    from trainers import EpisodicTrainer

    env = _faulty_wrapper(vectorization_mode=None, rollout_timeout=1.0)
    try:
        thetas = np.zeros((3, env.param_dim))
        thetas[2] = 0.7
        started = time.monotonic()
        with pytest.raises(
            TimeoutError, match=r"test/Faulty-v0: θ #2 ran for more than 1 s \(rollout_timeout\)"
        ):
            env.evaluate_batch(thetas)
        assert time.monotonic() - started < 5
        assert signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None)
        assert np.all(env.evaluate_batch(np.zeros((2, env.param_dim)))[0] == 0.0)
        model = EpisodicTrainer(env, n_rollouts=2, rollout_timeout=7.0, init_mean=np.zeros(env.param_dim))
        assert model._batch_env.unwrapped.rollout_timeout == 7.0
    finally:
        env.close()
