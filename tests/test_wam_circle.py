"""``dreps_gym/WamCircle-v0``: circle fit, synthetic demonstration, θ = 0 = demonstration, cost terms, joint
limits, FK against PyBullet, Gymnasium/SB3 checks, determinism and input validation."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from conftest import assert_passes_env_checkers

from envs.wam.circle import (
    MOTION_TIME,
    RECORDING_RATE,
    SAMPLE_DT,
    Circle,
    WamCircleEnv,
    fit_circle,
    make_demonstration,
    wrist_positions,
)
from envs.wam.model import JOINT_LOWER, JOINT_UPPER, WamKinematics

D = 84
N_SAMPLES = round(MOTION_TIME / SAMPLE_DT) + 1


@pytest.fixture(scope="module")
def env() -> Iterator[WamCircleEnv]:
    environment = WamCircleEnv(info_paths=True)
    environment.reset(seed=0)
    yield environment
    environment.close()


def _unit(vector: list[float]) -> np.ndarray:
    v = np.asarray(vector, dtype=np.float64)
    return v / np.linalg.norm(v)


KNOWN = Circle(center=np.array([0.4, -0.2, 0.7]), normal=_unit([0.3, -0.5, 0.8]), radius=0.17)


# ---------------------------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("arc", [2 * np.pi, 1.2])  # a full loop, and a third of one
def test_circle_fit_recovers_a_known_circle(arc: float) -> None:
    angles = np.sort(np.random.default_rng(3).uniform(0.0, arc, 60))  # uneven spacing
    fitted = fit_circle(KNOWN.points(angles))
    np.testing.assert_allclose(fitted.center, KNOWN.center, atol=1e-6)
    np.testing.assert_allclose(fitted.normal, KNOWN.normal, atol=1e-6)  # points turn anticlockwise
    assert fitted.radius == pytest.approx(KNOWN.radius, abs=1e-6)


def test_circle_fit_normal_follows_the_sense_of_rotation() -> None:
    angles = np.linspace(2 * np.pi, 0.0, 50)  # clockwise about KNOWN.normal
    np.testing.assert_allclose(fit_circle(KNOWN.points(angles)).normal, -KNOWN.normal, atol=1e-9)


def test_circle_fit_is_geometric_on_noisy_points() -> None:
    """The geometric fit beats the algebraic start it refines: smaller sum of squared distances."""
    rng = np.random.default_rng(1)
    points = KNOWN.points(np.linspace(0, 2 * np.pi, 200)) + rng.normal(0.0, 0.01, (200, 3))
    fitted = fit_circle(points)
    assert np.sum(fitted.distance(points) ** 2) <= np.sum(KNOWN.distance(points) ** 2)
    assert fitted.radius == pytest.approx(KNOWN.radius, abs=5e-3)


def test_radial_projection_is_the_nearest_circle_point() -> None:
    points = KNOWN.center + np.random.default_rng(2).normal(0.0, 0.2, (100, 3))
    projected = KNOWN.radial_projection(points)
    np.testing.assert_allclose(KNOWN.distance(projected), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(points - projected, axis=1), KNOWN.distance(points), atol=1e-12)
    dense = KNOWN.points(np.linspace(0, 2 * np.pi, 20001))
    brute = np.min(np.linalg.norm(points[:, None] - dense[None], axis=2), axis=1)
    np.testing.assert_allclose(KNOWN.distance(points), brute, atol=1e-4)


@pytest.mark.parametrize("points", [np.zeros((2, 3)), np.zeros((5, 2)), np.full((5, 3), np.nan)])
def test_circle_fit_refuses_bad_points(points: np.ndarray) -> None:
    with pytest.raises(ValueError, match="points"):
        fit_circle(points)


def test_closed_form_wrist_matches_the_dh_model() -> None:
    q = np.random.default_rng(4).uniform(JOINT_LOWER, JOINT_UPPER, (200, 7))
    np.testing.assert_allclose(wrist_positions(q), WamKinematics().wrist_points(q), atol=1e-12)
    np.testing.assert_allclose(wrist_positions(q.reshape(10, 20, 7)).reshape(200, 3), wrist_positions(q))


# ---------------------------------------------------------------------------------------------- demo
def test_demonstration_is_a_20s_joint_recording_within_limits() -> None:
    demo = make_demonstration(0)
    n = round(MOTION_TIME * RECORDING_RATE) + 1
    assert demo.joints.shape == (n, 7) and demo.hand_path.shape == (n, 3)
    assert demo.times[-1] == pytest.approx(MOTION_TIME)
    assert demo.ik_error < 1e-6  # the joints really put the wrist on the hand path
    np.testing.assert_allclose(wrist_positions(demo.joints), demo.hand_path, atol=1e-6)
    assert np.all(demo.joints >= JOINT_LOWER + 0.5) and np.all(demo.joints <= JOINT_UPPER - 0.5)
    speed = np.abs(np.diff(demo.joints, axis=0)) * RECORDING_RATE
    assert speed.max() < 1.0 and np.all(speed[:5] < 1e-3) and np.all(speed[-5:] < 1e-3)  # rest at both ends


def test_demonstration_is_inaccurate_on_purpose() -> None:
    demo = make_demonstration(0)
    off_intended = demo.intended.distance(demo.hand_path)
    assert 0.01 < off_intended.mean() < 0.05 and off_intended.max() < 0.08
    swept = np.unwrap(np.arctan2(*((demo.hand_path - demo.intended.center) @ demo.intended.basis.T).T[::-1]))
    assert abs(swept[-1] - swept[0]) == pytest.approx(2 * np.pi, abs=0.3)  # one loop, roughly


def test_demonstration_is_deterministic_per_seed() -> None:
    first, again = make_demonstration(0), make_demonstration.__wrapped__(0)  # cached and freshly built
    np.testing.assert_array_equal(first.joints, again.joints)
    other = make_demonstration(1)
    assert np.max(np.abs(other.hand_path - first.hand_path)) > 0.005
    assert not first.joints.flags.writeable


# ---------------------------------------------------------------------------------------------- cost
def test_theta_zero_replays_the_demonstration(env: WamCircleEnv) -> None:
    _, info = env.evaluate_batch(np.zeros(D))
    recorded = wrist_positions(env.demonstration.joints[:: round(SAMPLE_DT * RECORDING_RATE)])
    gap = np.linalg.norm(info["wrist_path"][0] - recorded, axis=1)
    assert info["wrist_path"].shape == (1, N_SAMPLES, 3)
    assert gap.max() < 5e-3 and gap.mean() < 2e-3


def test_reward_at_theta_zero_is_the_demonstrations_cost(env: WamCircleEnv) -> None:
    _, reward, _, _, info = env.step(np.zeros(D, dtype=np.float32))
    assert reward == pytest.approx(-env.demonstration_cost, rel=1e-12)
    # The same from the geometry alone: distance of the demonstration to the circle, and accelerations by
    # finite differences of its joint trajectory.
    assert info["tracking_error"] == pytest.approx(np.mean(env.circle.distance(env.demo_path)), rel=1e-12)
    accelerations = np.gradient(np.gradient(env.demo_joints, SAMPLE_DT, axis=0), SAMPLE_DT, axis=0)
    by_differences = np.mean(np.sum(accelerations[2:-2] ** 2, axis=1))
    assert info["mean_squared_acceleration"] == pytest.approx(by_differences, rel=0.05)
    assert info["acceleration_penalty"] == pytest.approx(0.1 * info["mean_squared_acceleration"])


def test_circle_is_fitted_to_the_demonstration(env: WamCircleEnv) -> None:
    refit = fit_circle(env.demo_path)
    np.testing.assert_allclose(env.circle.center, refit.center)
    assert env.circle.radius == pytest.approx(refit.radius)
    intended = env.demonstration.intended
    assert np.linalg.norm(env.circle.center - intended.center) < 0.03
    assert abs(env.circle.radius - intended.radius) < 0.02 and env.circle.normal @ intended.normal > 0.98


def test_reward_is_minus_the_sum_of_both_terms(env: WamCircleEnv) -> None:
    thetas = np.random.default_rng(5).normal(size=(20, D))
    rewards, info = env.evaluate_batch(thetas)
    np.testing.assert_allclose(rewards, -(info["tracking_error"] + info["acceleration_penalty"]), rtol=1e-12)
    deviations = np.linalg.norm(info["wrist_path"] - env.reference_points, axis=2)
    np.testing.assert_allclose(info["tracking_error"], deviations.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(info["max_deviation"], deviations.max(axis=1), rtol=1e-12)
    no_penalty = WamCircleEnv(acceleration_weight=0.0)
    np.testing.assert_allclose(no_penalty.evaluate_batch(thetas)[0], -info["tracking_error"], rtol=1e-12)


def test_initial_policy_explores_within_the_joint_limits(env: WamCircleEnv) -> None:
    thetas = np.random.default_rng(6).normal(size=(1000, D))
    rewards, info = env.evaluate_batch(thetas)
    assert info["within_limits"].mean() >= 0.99 and not info["clipped"].any()
    spread = info["max_deviation"] - env.evaluate_batch(np.zeros(D))[1]["max_deviation"]
    assert np.median(spread) > 0.02  # centimetres of change: exploration the task can learn from
    assert rewards.std() > 0.2 * env.demonstration_cost  # rollouts differ enough to rank them


def test_wrist_parameters_move_the_wrist_and_the_others_do_not(env: WamCircleEnv) -> None:
    base = env.evaluate_batch(np.zeros(D))[1]["wrist_path"][0]
    for joint, moves in ((0, True), (3, True), (4, False), (6, False)):
        theta = np.zeros(D)
        theta[12 * joint + 6] = 1.0
        shift = np.linalg.norm(env.evaluate_batch(theta)[1]["wrist_path"][0] - base, axis=1).max()
        assert (shift == pytest.approx(0.03, rel=0.5)) if moves else shift < 1e-12


def test_joint_limits_clip_and_are_reported(env: WamCircleEnv) -> None:
    theta = np.zeros(D)
    theta[36:48] = env.action_space.high[0]  # the elbow bent by ~0.8 rad: beyond its 3.1 rad limit
    _, info = env.evaluate_batch(theta)
    commanded, _ = env.joint_trajectories(theta[None])
    assert not info["within_limits"][0]
    assert info["limit_excess"][0] == pytest.approx(np.max(commanded - JOINT_UPPER), rel=1e-12)
    clipped = np.clip(commanded[0], JOINT_LOWER, JOINT_UPPER)
    np.testing.assert_allclose(info["wrist_path"][0], wrist_positions(clipped), atol=1e-15)


def test_a_few_reps_updates_improve_on_the_demonstration(env: WamCircleEnv) -> None:
    from trainers.strategies import make_strategy

    strategy = make_strategy("reps", np.zeros(D), np.eye(D), seed=0, epsilon=0.5, n_reuse=200)
    for _ in range(8):
        thetas = strategy.ask(50)
        strategy.tell(thetas, env.evaluate_batch(thetas)[0])
    assert -env.evaluate_batch(strategy.mean)[0][0] < 0.95 * env.demonstration_cost


# ---------------------------------------------------------------------------------------------- PyBullet
def test_wrist_path_agrees_with_pybullet(env: WamCircleEnv) -> None:
    from envs.wam.sim import BulletSim, WamRobot

    theta = np.random.default_rng(7).normal(size=D)
    _, info = env.evaluate_batch(theta)
    joints, _ = env.joint_trajectories(theta[None])
    sim = BulletSim()
    try:
        robot = WamRobot(sim)
        c = sim.client
        links = {c.getJointInfo(robot.body, j)[12].decode(): j for j in range(c.getNumJoints(robot.body))}
        for k in np.linspace(0, N_SAMPLES - 1, 12).astype(int):
            robot.reset_joints(joints[0, k])
            wrist = c.getLinkState(robot.body, links["wam_link6"], computeForwardKinematics=True)[4]
            np.testing.assert_allclose(wrist, info["wrist_path"][0, k], atol=1e-6)
    finally:
        sim.close()


def test_render_shows_circle_and_last_path() -> None:
    env = WamCircleEnv(render_mode="rgb_array")
    try:
        env.reset(seed=0)
        before = env.render()
        env.step(np.zeros(D))
        after = env.render()
        assert before.shape == after.shape == (240, 320, 3) and after.dtype == np.uint8
        green = np.all(before == (40, 170, 60), axis=2).sum()
        orange = np.all(after == (230, 120, 20), axis=2).sum()
        assert green > 100 and orange > 100 and not np.all(before == (230, 120, 20), axis=2).any()
    finally:
        env.close()
    assert WamCircleEnv().render() is None  # no render mode, no image


# ---------------------------------------------------------------------------------------------- API
def test_spaces(env: WamCircleEnv) -> None:
    space = env.action_space
    assert space.shape == (D,) and space.dtype == np.float32 and env.param_dim == D
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    obs, _ = env.reset(seed=1)
    assert obs.shape == (1,) and env.observation_space.contains(obs)


def test_gymnasium_and_sb3_checkers_pass() -> None:
    assert_passes_env_checkers(WamCircleEnv(render_mode="rgb_array"))


def test_same_seed_same_result(env: WamCircleEnv) -> None:
    thetas = np.random.default_rng(8).normal(size=(4, D))
    env.reset(seed=3)
    rewards, _ = env.evaluate_batch(thetas)
    other = WamCircleEnv(demo_seed=0)
    other.reset(seed=3)
    np.testing.assert_array_equal(other.evaluate_batch(thetas)[0], rewards)
    np.testing.assert_array_equal(env.evaluate_batch(thetas[::-1])[0], rewards[::-1])  # order-free
    assert other.step(thetas[1])[1] == pytest.approx(rewards[1], rel=1e-12)
    different = WamCircleEnv(demo_seed=1)
    assert different.evaluate_batch(np.zeros(D))[0][0] != pytest.approx(rewards[0])


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(83), "shape"),
        (np.zeros((2, 3)), "shape"),
        (np.zeros((2, 2, D)), "shape"),
        (np.full(D, np.nan), "NaN"),
        (np.full(D, np.inf), "inf"),
    ],
)
def test_bad_actions_are_refused(env: WamCircleEnv, action: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_out_of_range_actions_are_clipped_and_flagged(env: WamCircleEnv) -> None:
    big = np.full(D, 100.0)
    rewards, info = env.evaluate_batch(np.stack([big, env.action_space.high.astype(np.float64)]))
    assert info["clipped"].tolist() == [True, False] and rewards[0] == rewards[1]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"demo_seed": -1}, "demo_seed"),
        ({"demo_seed": 1.5}, "demo_seed"),
        ({"wrist_scale": 0.0}, "wrist_scale"),
        ({"joint_scale": np.nan}, "joint_scale"),
        ({"acceleration_weight": -0.1}, "acceleration_weight"),
        ({"action_bound": 0.0}, "action_bound"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_options_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=message):  # TypeError for a non-integer seed
        WamCircleEnv(**kwargs)
