"""The one module that talks to PyBullet: the client, the WAM robot and the bottle scene.

Every environment instance owns its own ``BulletClient`` in DIRECT mode (never the global connection),
so several environments, tests or worker processes can run side by side, and ``close`` really frees
the physics server. Robot and scene are separate classes (as in panda-gym): the robot knows joints
and motors, the scene knows the table and bottles, and the environment only wires them together.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dreps_gym.extras import require
from envs.wam.geometry import BOTTLE_RGBA
from envs.wam.model import N_JOINTS


@contextlib.contextmanager
def _quiet_c_output() -> Iterator[None]:
    """Silence what PyBullet's C code prints on import ("pybullet build time") and on connect
    ("argv[0]="): both bypass Python's streams, so the process's stdout/stderr descriptors are muted."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError):
            stream.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with _quiet_c_output():
    _PURPOSE = "the WAM tasks (dreps_gym/WamBottles-v0, dreps_gym/WamCircle-v0)"
    p = require("pybullet", _PURPOSE)
    bullet_client = require("pybullet_utils.bullet_client", _PURPOSE)

if TYPE_CHECKING:
    from envs.wam.geometry import BottleLayout

URDF_PATH = Path(__file__).resolve().parent / "assets" / "wam7.urdf"
#: Names of the WAM's actuated joints and of the tool-tip link in the URDF.
JOINT_NAMES = tuple(f"wam_joint{k}" for k in range(1, N_JOINTS + 1))
TIP_LINK = "wam_tool_tip"


class BulletSim:
    """Owns one PyBullet physics server (DIRECT) and the stepping / rendering around it."""

    def __init__(self, time_step: float = 1.0 / 240.0) -> None:
        with _quiet_c_output():
            self.client = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.time_step = float(time_step)
        self.client.setPhysicsEngineParameter(fixedTimeStep=self.time_step, deterministicOverlappingPairs=1)
        self.client.setGravity(0.0, 0.0, -9.81)
        self._saved_state: int | None = None

    @property
    def client_id(self) -> int:
        return int(self.client._client)

    def step(self, n_steps: int = 1) -> None:
        for _ in range(n_steps):
            self.client.stepSimulation()

    def save(self) -> None:
        """Remember the current full state (contacts included) so every rollout starts identically."""
        self._saved_state = self.client.saveState()

    def restore(self) -> None:
        if self._saved_state is None:
            raise RuntimeError("BulletSim.restore called before save")
        self.client.restoreState(stateId=self._saved_state)

    def create_box(self, half_extents: np.ndarray, position: np.ndarray, rgba: tuple[float, ...]) -> int:
        """A static box (mass 0), e.g. the table."""
        collision = self.client.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents))
        visual = self.client.createVisualShape(p.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=rgba)
        return self.client.createMultiBody(0.0, collision, visual, basePosition=list(position))

    def create_cylinder(
        self, radius: float, height: float, mass: float, position: np.ndarray, rgba: tuple[float, ...]
    ) -> int:
        """A dynamic upright cylinder, e.g. a bottle; ``position`` is its centre."""
        collision = self.client.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height)
        visual = self.client.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=rgba)
        return self.client.createMultiBody(mass, collision, visual, basePosition=list(position))

    def render_top_view(
        self, center: np.ndarray, width: int, height: int, view_width: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """TinyRenderer image ``(height, width, 3)`` uint8 looking straight down, and the 4×4 matrix
        mapping homogeneous world points to normalised device coordinates (to overlay drawings)."""
        eye_height, near = 2.0, 1.0
        eye = [float(center[0]), float(center[1]), eye_height]
        # Up = −x: the robot (x = 0) is at the top of the image and +y points right.
        view = self.client.computeViewMatrix(eye, [eye[0], eye[1], 0.0], [-1.0, 0.0, 0.0])
        half_w = view_width / 2.0 * near / eye_height  # the frustum at the near plane, table at eye_height
        half_h = half_w * height / width
        projection = self.client.computeProjectionMatrix(-half_w, half_w, -half_h, half_h, near, 3.0)
        return self._camera_image(view, projection, width, height)

    def render_perspective(
        self, eye: np.ndarray, target: np.ndarray, width: int, height: int, fov_degrees: float = 45.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """TinyRenderer image from ``eye`` looking at ``target`` (z up), and the world → NDC matrix."""
        view = self.client.computeViewMatrix(list(map(float, eye)), list(map(float, target)), [0.0, 0.0, 1.0])
        projection = self.client.computeProjectionMatrixFOV(fov_degrees, width / height, 0.1, 5.0)
        return self._camera_image(view, projection, width, height)

    def _camera_image(
        self, view: list[float], projection: list[float], width: int, height: int
    ) -> tuple[np.ndarray, np.ndarray]:
        _, _, rgba, _, _ = self.client.getCameraImage(
            width, height, view, projection, renderer=p.ER_TINY_RENDERER
        )
        image = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3].copy()
        to_ndc = np.asarray(projection).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T
        return image, to_ndc

    def close(self) -> None:
        """Disconnect the physics server; safe to call twice."""
        if getattr(self, "client", None) is not None:
            with contextlib.suppress(p.error):
                self.client.disconnect()
            self.client = None


class WamRobot:
    """The WAM in a :class:`BulletSim`: fixed base, position-controlled joints, a tool tip to read."""

    def __init__(self, sim: BulletSim, base_position: np.ndarray = (0.0, 0.0, 0.0)) -> None:
        self.sim = sim
        c = sim.client
        self.body = c.loadURDF(str(URDF_PATH), basePosition=list(base_position), useFixedBase=True)
        by_name = {c.getJointInfo(self.body, j)[1].decode(): j for j in range(c.getNumJoints(self.body))}
        links = {c.getJointInfo(self.body, j)[12].decode(): j for j in range(c.getNumJoints(self.body))}
        self.joint_indices = [by_name[name] for name in JOINT_NAMES]
        self.tip_link = links[TIP_LINK]
        self.max_forces = [c.getJointInfo(self.body, j)[10] for j in self.joint_indices]

    def reset_joints(self, joints: np.ndarray) -> None:
        """Teleport to ``joints`` at rest (no dynamics) and hold them there."""
        for index, value in zip(self.joint_indices, joints, strict=True):
            self.sim.client.resetJointState(self.body, index, float(value), 0.0)
        self.command(joints, np.zeros(N_JOINTS))

    def command(self, joints: np.ndarray, velocities: np.ndarray) -> None:
        """Position control towards ``joints`` with velocity feed-forward ``velocities``."""
        self.sim.client.setJointMotorControlArray(
            self.body,
            self.joint_indices,
            p.POSITION_CONTROL,
            targetPositions=[float(v) for v in joints],
            targetVelocities=[float(v) for v in velocities],
            forces=self.max_forces,
            positionGains=[0.3] * N_JOINTS,
            velocityGains=[1.0] * N_JOINTS,
        )

    def joint_positions(self) -> np.ndarray:
        states = self.sim.client.getJointStates(self.body, self.joint_indices)
        return np.array([s[0] for s in states])

    def tip_position(self) -> np.ndarray:
        state = self.sim.client.getLinkState(self.body, self.tip_link, computeForwardKinematics=True)
        return np.asarray(state[4])


class BottleScene:
    """Table and bottles of a :class:`BottleLayout` in a :class:`BulletSim`, and what fell over."""

    def __init__(self, sim: BulletSim, layout: BottleLayout) -> None:
        self.sim, self.layout = sim, layout
        half = np.asarray(layout.table_size) / 2.0
        self.table = sim.create_box(half, (*layout.table_center, -half[2]), rgba=(0.72, 0.56, 0.38, 1.0))
        self.initial_positions = np.array(
            [(*xy, layout.bottle_height / 2.0) for xy in layout.bottle_positions]
        )
        self.bottles = [
            sim.create_cylinder(
                layout.bottle_radius, layout.bottle_height, layout.bottle_mass, pos, BOTTLE_RGBA
            )
            for pos in self.initial_positions
        ]
        for body in (self.table, *self.bottles):
            sim.client.changeDynamics(body, -1, lateralFriction=0.6)

    def reset(self) -> None:
        """Stand every bottle upright at its place, at rest."""
        for body, pos in zip(self.bottles, self.initial_positions, strict=True):
            self.sim.client.resetBasePositionAndOrientation(body, pos.tolist(), [0.0, 0.0, 0.0, 1.0])
            self.sim.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def bottle_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres ``(n, 3)`` and tilt angles ``(n,)`` (rad, between bottle axis and vertical)."""
        positions, tilts = [], []
        for body in self.bottles:
            pos, quat = self.sim.client.getBasePositionAndOrientation(body)
            axis_z = np.asarray(self.sim.client.getMatrixFromQuaternion(quat))[8]
            positions.append(pos)
            tilts.append(np.arccos(np.clip(axis_z, -1.0, 1.0)))
        return np.asarray(positions), np.asarray(tilts)

    def bottles_down(self, max_tilt: float = np.pi / 4) -> np.ndarray:
        """Boolean per bottle: tilted more than ``max_tilt`` or moved more than its radius."""
        positions, tilts = self.bottle_poses()
        moved = np.linalg.norm(positions[:, :2] - self.initial_positions[:, :2], axis=1)
        return (tilts > max_tilt) | (moved > self.layout.bottle_radius)
