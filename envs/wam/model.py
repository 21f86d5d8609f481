"""Kinematics of the 7-DoF Barrett WAM from its standard Denavit–Hartenberg parameters, batched in numpy.

Why not ask PyBullet? The kinematic backend of the bottle task and the wrist-circle task evaluate
thousands of configurations per policy update without any physics; a batched numpy model does that
in microseconds per configuration and needs no simulator. The URDF in ``assets/wam7.urdf`` is written
from the same DH table and a test checks that both agree to 1e-6 m.

DH convention (standard): frame i = frame i−1 · Rz(q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i). Frame 0 sits on the
first joint axis, :data:`BASE_HEIGHT` above the mount. Frame 5 (= frame 6) is the wrist centre, where
the last three axes meet; frame 7 is the flange, 0.06 m further along the last axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_JOINTS = 7
DH_A = np.array([0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([-np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, 0.0])
DH_D = np.array([0.0, 0.0, 0.55, 0.0, 0.3, 0.0, 0.06])
#: Height of the first joint's DH frame above the robot's mounting surface.
BASE_HEIGHT = 0.346
JOINT_LOWER = np.array([-2.6, -2.0, -2.8, -0.9, -4.76, -1.57, -3.0])
JOINT_UPPER = np.array([2.6, 2.0, 2.8, 3.1, 1.24, 1.57, 3.0])
#: Index of the DH frame at the wrist centre (intersection of joints 5, 6 and 7).
WRIST_FRAME = 5
#: The straight tool of ``assets/wam7.urdf``: length from the flange to the tip along the flange z axis,
#: and radius.
TOOL_LENGTH = 0.15
TOOL_RADIUS = 0.02


@dataclass(frozen=True)
class IKResult:
    """Joint solutions ``(n, 7)`` and the remaining position / tool-axis errors per target."""

    joints: np.ndarray
    position_error: np.ndarray
    axis_error: np.ndarray
    iterations: int


class WamKinematics:
    """Batched forward kinematics, Jacobian and damped-least-squares IK of the WAM plus a straight tool.

    ``base_position`` is where the mount sits in the world (the base is not rotated);
    ``tool_length`` extends the flange along its z axis to the tool tip.
    """

    def __init__(self, base_position: np.ndarray = (0.0, 0.0, 0.0), tool_length: float = 0.0) -> None:
        self.base_position = np.asarray(base_position, dtype=np.float64).reshape(3)
        self.tool_length = float(tool_length)
        self.lower, self.upper = JOINT_LOWER.copy(), JOINT_UPPER.copy()

    # ------------------------------------------------------------------ forward kinematics
    def frames(self, joints: np.ndarray) -> np.ndarray:
        """World transforms of DH frames 0..7 and the tool tip: shape ``(n, 9, 4, 4)``.

        Index 0 is the frame on the first joint axis, index k the frame after joint k, index 8 the tip.
        """
        q = self._check_joints(joints)
        n = len(q)
        out = np.empty((n, N_JOINTS + 2, 4, 4))
        base = np.eye(4)
        base[:3, 3] = self.base_position + np.array([0.0, 0.0, BASE_HEIGHT])
        out[:, 0] = base
        links = _dh_transforms(q)
        for k in range(N_JOINTS):
            out[:, k + 1] = out[:, k] @ links[:, k]
        tip = np.eye(4)
        tip[2, 3] = self.tool_length
        out[:, N_JOINTS + 1] = out[:, N_JOINTS] @ tip
        return out

    def forward(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool-tip positions ``(n, 3)`` and rotation matrices ``(n, 3, 3)``."""
        tip = self.frames(joints)[:, -1]
        return tip[:, :3, 3], tip[:, :3, :3]

    def flange(self, joints: np.ndarray) -> np.ndarray:
        """Flange (DH frame 7) transforms ``(n, 4, 4)``."""
        return self.frames(joints)[:, N_JOINTS]

    def wrist_points(self, joints: np.ndarray) -> np.ndarray:
        """Wrist-centre positions ``(n, 3)``: the point the wrist-circle task tracks."""
        return self.frames(joints)[:, WRIST_FRAME, :3, 3]

    # ------------------------------------------------------------------ Jacobian
    def jacobian(self, joints: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
        """Geometric Jacobian of the tool tip ``(n, 6, 7)``: rows 0–2 linear, 3–5 angular velocity.

        Joint k turns about the z axis of DH frame k−1, so column k is [z × (p − o); z].
        """
        f = self.frames(joints) if frames is None else frames
        axes = f[:, :N_JOINTS, :3, 2]
        origins = f[:, :N_JOINTS, :3, 3]
        tip = f[:, -1, :3, 3]
        linear = np.cross(axes, tip[:, None, :] - origins)
        return np.concatenate([linear, axes], axis=2).transpose(0, 2, 1)

    # ------------------------------------------------------------------ inverse kinematics
    def inverse(
        self,
        target_positions: np.ndarray,
        initial_joints: np.ndarray,
        tool_axis: np.ndarray = (0.0, 0.0, -1.0),
        rest_joints: np.ndarray | None = None,
        iterations: int = 60,
        damping: float = 1e-3,
        posture_gain: float = 0.2,
        tolerance: float = 1e-7,
    ) -> IKResult:
        """Damped least squares for tip position and tool-axis direction, batched over targets.

        Five constraints (3 position, 2 for the axis — the spin about the tool axis is free) leave two
        redundant DoF; they are pulled towards ``rest_joints`` in the Jacobian's null space so that
        neighbouring targets get neighbouring solutions (smooth joint trajectories from a batch solve).
        Joint limits are enforced by clipping each iterate. ``axis_error`` in the result is the angle (rad)
        between the tool axis and ``tool_axis``.
        """
        targets = np.asarray(target_positions, dtype=np.float64).reshape(-1, 3)
        q = np.broadcast_to(self._check_joints(initial_joints), (len(targets), N_JOINTS)).copy()
        rest = q.copy() if rest_joints is None else np.broadcast_to(rest_joints, q.shape).astype(np.float64)
        axis = np.asarray(tool_axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        basis = _orthonormal_complement(axis)
        eye5 = np.eye(5)
        done = 0
        for done in range(1, iterations + 1):  # noqa: B007 - the count is reported
            f = self.frames(q)
            error = self._task_error(f, targets, axis, basis)
            if np.max(np.abs(error)) < tolerance:
                break
            J = self.jacobian(q, f)
            J = np.concatenate([J[:, :3], basis @ J[:, 3:]], axis=1)
            Jt = J.transpose(0, 2, 1)
            JJt = J @ Jt
            step = (Jt @ np.linalg.solve(JJt + damping * eye5, error[:, :, None]))[:, :, 0]
            # The null-space projector uses the (almost) exact pseudo-inverse: a damped one would leak the
            # posture pull into the task and leave a steady-state error.
            null = np.eye(N_JOINTS) - Jt @ np.linalg.solve(JJt + 1e-12 * eye5, J)
            step += posture_gain * (null @ (rest - q)[:, :, None])[:, :, 0]
            q = np.clip(q + step, self.lower, self.upper)
        tip = self.frames(q)[:, -1]
        position_error = np.linalg.norm(targets - tip[:, :3, 3], axis=1)
        axis_error = np.arccos(np.clip(tip[:, :3, 2] @ axis, -1.0, 1.0))
        return IKResult(q, position_error, axis_error, done)

    @staticmethod
    def _task_error(
        frames: np.ndarray, targets: np.ndarray, axis: np.ndarray, basis: np.ndarray
    ) -> np.ndarray:
        """``(n, 5)``: position error and the rotation turning the tool axis onto ``axis``, in ``basis``.

        Only rotations orthogonal to the target axis matter (the spin about it is free), so the angular
        part is expressed in the two directions of ``basis`` and the task has five rows.
        """
        tip = frames[:, -1]
        position_error = targets - tip[:, :3, 3]
        rotation_error = np.cross(tip[:, :3, 2], axis) @ basis.T
        return np.concatenate([position_error, rotation_error], axis=1)

    # ------------------------------------------------------------------ helpers
    def within_limits(self, joints: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean ``(n,)``: every joint at least ``margin`` inside its limits."""
        q = self._check_joints(joints)
        return np.all((q >= self.lower + margin) & (q <= self.upper - margin), axis=1)

    @staticmethod
    def _check_joints(joints: np.ndarray) -> np.ndarray:
        q = np.asarray(joints, dtype=np.float64)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != N_JOINTS:
            raise ValueError(f"joints must have shape (7,) or (n, 7), got {np.shape(joints)}")
        return q


def _orthonormal_complement(axis: np.ndarray) -> np.ndarray:
    """``(2, 3)``: two unit vectors orthogonal to ``axis`` and to each other."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(axis, first)])


def _dh_transforms(q: np.ndarray) -> np.ndarray:
    """``(n, 7, 4, 4)``: Rz(q) Tz(d) Tx(a) Rx(α) for every joint of every configuration."""
    ct, st = np.cos(q), np.sin(q)
    ca, sa = np.cos(DH_ALPHA), np.sin(DH_ALPHA)
    T = np.zeros((*q.shape, 4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, DH_A * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, DH_A * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, DH_D
    T[..., 3, 3] = 1.0
    return T
