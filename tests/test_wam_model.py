"""WAM kinematics: numpy FK against PyBullet on our URDF, the Jacobian, and the batched IK."""

from __future__ import annotations

import numpy as np
import pytest

from envs.wam.model import (
    DH_A,
    DH_D,
    JOINT_LOWER,
    JOINT_UPPER,
    TOOL_LENGTH,
    WRIST_FRAME,
    WamKinematics,
)

BASE = np.array([0.1, -0.2, 0.3])
REST = np.array([0.0, 0.98, 0.0, 2.25, 0.0, -0.09, 0.0])


@pytest.fixture(scope="module")
def configurations() -> np.ndarray:
    return np.random.default_rng(0).uniform(JOINT_LOWER, JOINT_UPPER, size=(25, 7))


def test_zero_configuration_points_straight_up() -> None:
    """At q = 0 the WAM stands upright: the flange is above the base by 0.346 + 0.55 + 0.3 + 0.06 m."""
    kin = WamKinematics(BASE)
    flange = kin.flange(np.zeros(7))[0]
    upright = np.array([0.0, 0.0, 0.346 + 0.55 + 0.3 + 0.06])
    np.testing.assert_allclose(flange[:3, 3], BASE + upright, atol=1e-12)
    assert DH_A[2] == 0.045 and DH_D[4] == 0.3


def test_forward_kinematics_matches_pybullet(configurations: np.ndarray) -> None:
    pybullet = pytest.importorskip("pybullet")
    from envs.wam.sim import URDF_PATH, BulletSim

    sim = BulletSim()
    try:
        c = sim.client
        body = c.loadURDF(str(URDF_PATH), basePosition=BASE.tolist(), useFixedBase=True)
        links = {c.getJointInfo(body, j)[12].decode(): j for j in range(c.getNumJoints(body))}
        kin = WamKinematics(BASE, tool_length=TOOL_LENGTH)
        frames = kin.frames(configurations)
        for q, f in zip(configurations, frames, strict=True):
            for j, value in enumerate(q):
                c.resetJointState(body, j, float(value))
            for link, k in (("wam_flange", 7), ("wam_tool_tip", 8)):
                state = c.getLinkState(body, links[link], computeForwardKinematics=True)
                np.testing.assert_allclose(state[4], f[k, :3, 3], atol=1e-6)
                rotation = np.reshape(pybullet.getMatrixFromQuaternion(state[5]), (3, 3))
                np.testing.assert_allclose(rotation, f[k, :3, :3], atol=1e-6)
            wrist = c.getLinkState(body, links["wam_link6"], computeForwardKinematics=True)[4]
            np.testing.assert_allclose(wrist, f[WRIST_FRAME, :3, 3], atol=1e-6)
    finally:
        sim.close()


def test_wrist_points_are_frame_five(configurations: np.ndarray) -> None:
    kin = WamKinematics(BASE, tool_length=TOOL_LENGTH)
    np.testing.assert_allclose(kin.wrist_points(configurations), kin.frames(configurations)[:, 5, :3, 3])


def test_jacobian_matches_finite_differences(configurations: np.ndarray) -> None:
    kin = WamKinematics(BASE, tool_length=TOOL_LENGTH)
    q = configurations[:5]
    J = kin.jacobian(q)
    eps = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        plus, rot_plus = kin.forward(q + dq)
        minus, rot_minus = kin.forward(q - dq)
        np.testing.assert_allclose((plus - minus) / (2 * eps), J[:, :3, i], atol=1e-7)
        # Angular velocity from dR/dq = [ω]x R.
        dR = (rot_plus - rot_minus) / (2 * eps)
        skew = dR @ kin.forward(q)[1].transpose(0, 2, 1)
        omega = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
        np.testing.assert_allclose(omega, J[:, 3:, i], atol=1e-7)


def test_ik_reaches_tool_down_targets_in_a_batch() -> None:
    kin = WamKinematics(tool_length=TOOL_LENGTH)
    angles = np.linspace(-1.0, 1.0, 9)
    radii = np.array([0.35, 0.5, 0.75])
    targets = np.array([(r * np.cos(a), r * np.sin(a), 0.1) for r in radii for a in angles])
    seeds = np.tile(REST, (len(targets), 1))
    seeds[:, 0] = np.arctan2(targets[:, 1], targets[:, 0])
    result = kin.inverse(targets, seeds, rest_joints=seeds, iterations=30)
    assert result.position_error.max() < 1e-6
    assert result.axis_error.max() < 1e-6
    assert kin.within_limits(result.joints).all()
    position, rotation = kin.forward(result.joints)
    np.testing.assert_allclose(position, targets, atol=1e-6)
    np.testing.assert_allclose(rotation[:, :, 2], np.tile([0.0, 0.0, -1.0], (len(targets), 1)), atol=1e-6)


def test_ik_of_neighbouring_targets_gives_neighbouring_joints() -> None:
    """Smoothness matters: the joint trajectory of a path is solved as one batch, not step by step."""
    kin = WamKinematics(tool_length=TOOL_LENGTH)
    y = np.linspace(-0.35, 0.35, 141)
    targets = np.stack([np.full_like(y, 0.5), y, np.full_like(y, 0.1)], axis=1)
    seeds = np.tile(REST, (len(y), 1))
    seeds[:, 0] = np.arctan2(y, 0.5)
    joints = kin.inverse(targets, seeds, rest_joints=seeds, iterations=20).joints
    assert np.max(np.abs(np.diff(joints, axis=0))) < 0.05  # per 5 mm of path


def test_bad_joint_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="joints must have shape"):
        WamKinematics().frames(np.zeros(6))
