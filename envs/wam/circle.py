"""``dreps_gym/WamCircle-v0``: the WAM's wrist must follow a 3-D circle (paper Sec. III-C, Fig. 12).

The paper taught a real WAM a circle by hand, fitted the (very inaccurate) recording with a joint-space
DMP of 12 Gaussians per DoF — 84 parameters — and let REPS and DREPS improve it against the circle that
best fits the recording. The robot and its recording are not available, so this module re-creates the
task: a seeded synthetic "kinesthetic demonstration" (a wobbly, drifting, ellipse-like hand path turned
into joint space by IK), the same DMP, the same best-fitting circle and the same kind of cost. The task is
uni-modal — one circle, one way round — which is why the paper expects REPS and DREPS to behave alike.

Everything a rollout needs is numpy: the DMP is a linear map of its weights and the wrist centre depends
on the first four joints only, through a closed-form chain of DH transforms (:func:`wrist_positions`),
so a batch of 50 rollouts of 20 s costs a few milliseconds. PyBullet is used only to render.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces
from scipy.optimize import least_squares

from dreps_gym.validation import check_count
from envs import checks
from envs.dmp import DMP
from envs.episodic import BatchInfo, EpisodicEnv
from envs.wam.model import (
    BASE_HEIGHT,
    DH_A,
    DH_ALPHA,
    DH_D,
    JOINT_LOWER,
    JOINT_UPPER,
    N_JOINTS,
    WRIST_FRAME,
    WamKinematics,
)

if TYPE_CHECKING:  # PyBullet is imported only when the first frame is rendered
    from envs.wam.sim import BulletSim, WamRobot

#: Gaussians per DoF (paper: "12 Gaussians equally spaced in time were used for each DoF").
N_BASIS = 12
#: Duration of the demonstration and of every rollout (paper: "a complex 20-second movement").
MOTION_TIME = 20.0
#: Sampling rate of the synthetic kinesthetic recording (Hz).
RECORDING_RATE = 100.0
#: Interval (s) at which rollouts are sampled for the cost: 401 points per rollout. The wrist moves at
#: most ~6 cm/s, so points are ≤ 3 mm apart, far finer than the errors the cost has to see.
SAMPLE_DT = 0.05
#: Posture the teacher starts from, the IK seed and its rest posture: elbow bent, hand pointing forward
#: and slightly down, every joint at least 0.9 rad inside its limits.
DEMO_POSTURE = np.array([0.0, 0.6, 0.0, 1.9, 0.0, -0.6, 0.0])
#: DMP gains. The textbook α_z = 25 with Gaussians overlapping at 0.8 makes the position effects of
#: neighbouring weights so alike (the singular values of the 12 normalised position responses fall to
#: 0.2 % of the largest) that N(0, I) explores only a handful of distinct shapes and the corrections the
#: task needs sit in directions it barely samples. A stiffer system (α_z = 50, β_z = α_z / 4, still
#: critically damped) and narrower Gaussians (overlap 0.5) keep every weight's effect local (smallest
#: singular value 6 % of the largest) and still replay the demonstration to a few millimetres.
DMP_ALPHA_Z = 50.0
DMP_OVERLAP = 0.5
#: Largest accepted ``wrist_scale`` (m) and ``joint_scale`` (rad) per unit θ: beyond them a unit of θ
#: already moves the wrist by more than the arm's length or a joint by more than its range.
MAX_WRIST_SCALE = 1.0
MAX_JOINT_SCALE = 2.0 * np.pi
#: Default weight of the acceleration penalty, metres of tracking error per (rad/s²)² of mean squared
#: joint acceleration. A slow 20 s loop needs little acceleration: at θ = 0 the penalty is 4 % of the cost
#: and N(0, I) doubles it, so it discourages jerky corrections without competing with the tracking.
ACCELERATION_WEIGHT = 0.1


# ---------------------------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Circle:
    """A circle in 3-D: ``center``, unit ``normal`` of its plane, ``radius`` and an in-plane basis."""

    center: np.ndarray
    normal: np.ndarray
    radius: float

    @property
    def basis(self) -> np.ndarray:
        """``(2, 3)``: two orthonormal in-plane directions (u, v) with u × v = normal."""
        helper = np.array([0.0, 0.0, 1.0]) if abs(self.normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(helper, self.normal)
        u /= np.linalg.norm(u)
        return np.stack([u, np.cross(self.normal, u)])

    def points(self, angles: np.ndarray) -> np.ndarray:
        """Points ``(..., 3)`` of the circle at ``angles`` (rad, measured from u towards v)."""
        angles = np.asarray(angles, dtype=np.float64)[..., None]
        u, v = self.basis
        return self.center + self.radius * (np.cos(angles) * u + np.sin(angles) * v)

    def radial_projection(self, points: np.ndarray) -> np.ndarray:
        """The point of the circle nearest to each of ``points`` ``(..., 3)``: the same angle about the
        centre, in the plane, at the radius. (A point on the circle's axis has no nearest point; it is
        sent along u.)"""
        offset = np.asarray(points, dtype=np.float64) - self.center
        in_plane = offset - (offset @ self.normal)[..., None] * self.normal
        length = np.linalg.norm(in_plane, axis=-1, keepdims=True)
        direction = np.where(length > 1e-12, in_plane / np.maximum(length, 1e-12), self.basis[0])
        return self.center + self.radius * direction

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance of each of ``points`` ``(..., 3)`` to the circle, from its height above the
        plane and its distance to the axis (independent of :meth:`radial_projection`)."""
        offset = np.asarray(points, dtype=np.float64) - self.center
        height = offset @ self.normal
        to_axis = np.sqrt(np.maximum(np.einsum("...k,...k->...", offset, offset) - height**2, 0.0))
        return np.hypot(to_axis - self.radius, height)


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane through ``points`` ``(m, 3)``: (centroid, unit normal).

    The normal is the direction of least spread (last right singular vector of the centred points); its
    sign is chosen so that the points turn anticlockwise about it, which makes the fit independent of the
    SVD's arbitrary sign.
    """
    pts = _check_points(points)
    centroid = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centroid, full_matrices=False)
    normal = vt[2]
    turning = np.cross(pts[:-1] - centroid, pts[1:] - centroid).sum(axis=0)
    return centroid, normal if turning @ normal >= 0 else -normal


def fit_circle(points: np.ndarray) -> Circle:
    """The circle best fitting ``points`` ``(m, 3)``: a plane fit, then a circle fit in that plane.

    In the plane, the algebraic (Kåsa) fit x² + y² + D x + E y + F = 0 — linear least squares, exact for
    noiseless points — starts a geometric fit that minimises the sum of squared distances to the circle
    (what "best fitting" should mean for noisy points; the algebraic fit is biased towards small radii).
    """
    pts = _check_points(points)
    centroid, normal = fit_plane(pts)
    basis = Circle(centroid, normal, 1.0).basis
    xy = (pts - centroid) @ basis.T
    design = np.column_stack([xy, np.ones(len(xy))])
    (d, e, f), *_ = np.linalg.lstsq(design, -np.sum(xy**2, axis=1), rcond=None)
    center0 = -0.5 * np.array([d, e])
    radius0 = float(np.sqrt(max(center0 @ center0 - f, 0.0)))

    def residuals(params: np.ndarray) -> np.ndarray:
        return np.linalg.norm(xy - params[:2], axis=1) - params[2]

    solution = least_squares(residuals, np.array([*center0, radius0]), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    cx, cy, radius = solution.x
    return Circle(centroid + cx * basis[0] + cy * basis[1], normal, float(abs(radius)))


def _check_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise ValueError(f"points must have shape (m >= 3, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    return pts


def wrist_positions(joints: np.ndarray) -> np.ndarray:
    """Wrist centres ``(..., 3)`` of joint arrays ``(..., 7)``, with the robot's mount at the origin.

    The same point as :meth:`WamKinematics.wrist_points`, but computed by pushing the origin of DH frame 5
    back through the first five DH transforms with elementwise trigonometry instead of composing batches
    of 4×4 matrices: tens of times faster, which is what keeps a 20 s rollout under a millisecond.
    (Joints 6 and 7 cannot move the wrist centre; with a₅ = 0 neither can joint 5.)
    """
    q = np.asarray(joints, dtype=np.float64)
    x = np.zeros(q.shape[:-1])
    y, z = x.copy(), x.copy()
    for i in reversed(range(WRIST_FRAME)):
        cos_alpha, sin_alpha = np.cos(DH_ALPHA[i]), np.sin(DH_ALPHA[i])
        # Tz(d) Tx(a) Rx(α) applied to (x, y, z), then Rz(q_i).
        x1 = x + DH_A[i]
        y1 = cos_alpha * y - sin_alpha * z
        z = sin_alpha * y + cos_alpha * z + DH_D[i]
        cos_q, sin_q = np.cos(q[..., i]), np.sin(q[..., i])
        x, y = cos_q * x1 - sin_q * y1, sin_q * x1 + cos_q * y1
    return np.stack([x, y, z + BASE_HEIGHT], axis=-1)


# ---------------------------------------------------------------------------------------------- demo
@dataclass(frozen=True)
class Demonstration:
    """A synthetic kinesthetic recording at :data:`RECORDING_RATE`.

    ``intended``: the circle the teacher had in mind; ``hand_path`` ``(T, 3)``: where the wrist went;
    ``joints`` ``(T, 7)``: the recorded joint angles (IK of the hand path, tool axis held constant);
    ``ik_error``: the largest wrist position error of that IK (m).
    """

    times: np.ndarray
    intended: Circle
    hand_path: np.ndarray
    joints: np.ndarray
    ik_error: float


@functools.lru_cache(maxsize=8)
def make_demonstration(demo_seed: int = 0) -> Demonstration:
    """The demonstration of ``demo_seed``: deterministic, cached, arrays read-only.

    A teacher guiding the arm around a 15 cm circle in a vertical-ish plane in front of the robot does it
    badly in the ways people do: the loop is egg-shaped (2nd and 3rd radial harmonics, 8–14 % and 2–5 % of
    the radius), warped out of its plane (2–3 cm), drifts (≈ 1.5 cm per axis over the loop, so it does not
    close) and shakes slowly (three sinusoids per axis, ≈ 6 mm); the pace starts and ends at rest with 3 s
    ramps and wavers by ±10 % in between. Everything random is drawn from ``default_rng(demo_seed)``.
    The plane leans back by 0.15–0.35 rad. The wobble stays at ≤ 3 cycles per loop: 12 Gaussians over 20 s
    cannot follow faster detail, and the point of the task is a demonstration the DMP reproduces (to
    ~4 mm) but that misses the circle.
    The hand's axis is held fixed, so IK keeps joint 7 (the spin about it) at its rest angle, 0.
    """
    rng = np.random.default_rng(demo_seed)
    times = np.linspace(0.0, MOTION_TIME, round(MOTION_TIME * RECORDING_RATE) + 1)
    progress = _pace(times, rng)
    angle = 2.0 * np.pi * progress
    seed_kinematics = WamKinematics(tool_length=-DH_D[-1])  # "tool tip" = wrist centre
    posture_frames = seed_kinematics.frames(DEMO_POSTURE)[0]
    tilt = rng.uniform(0.15, 0.35)
    intended = Circle(
        center=posture_frames[-1, :3, 3].copy(),
        normal=np.array([np.cos(tilt), 0.0, np.sin(tilt)]),
        radius=0.15,
    )
    hand_path = _wobbly_loop(intended, angle, progress, rng)
    ik = seed_kinematics.inverse(
        hand_path,
        DEMO_POSTURE,
        tool_axis=posture_frames[-1, :3, 2],
        rest_joints=DEMO_POSTURE,
        iterations=100,
        tolerance=1e-9,
    )
    for array in (times, hand_path, ik.joints, intended.center, intended.normal):
        array.setflags(write=False)
    return Demonstration(times, intended, hand_path, ik.joints, float(ik.position_error.max()))


def _pace(times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Progress 0 → 1 along the loop: at rest at both ends (3 s sin² ramps), speed wavering ±10 %."""
    ramp = np.minimum(1.0, np.minimum(times, times[-1] - times) / 3.0)
    waver = 1.0 + 0.1 * np.sin(2.0 * np.pi * times / times[-1] * rng.uniform(0.8, 1.6) + rng.uniform(0, 6.3))
    speed = np.sin(0.5 * np.pi * ramp) ** 2 * waver
    progress = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]))])
    return progress / progress[-1]


def _wobbly_loop(
    intended: Circle, angle: np.ndarray, progress: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The hand path ``(T, 3)``: the intended circle, distorted, drifting and shaking (see above)."""
    phases = rng.uniform(0.0, 2.0 * np.pi, 3)
    radius = intended.radius * (
        1.0
        + rng.uniform(0.08, 0.14) * np.cos(2.0 * angle + phases[0])
        + rng.uniform(0.02, 0.05) * np.cos(3.0 * angle + phases[1])
    )
    u, v = intended.basis
    path = intended.center + radius[:, None] * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)
    path += (rng.uniform(0.02, 0.03) * np.cos(2.0 * angle + phases[2]))[:, None] * intended.normal
    path += progress[:, None] * rng.normal(0.0, 0.015, 3)
    for _ in range(3):
        cycles, phase = rng.uniform(0.5, 2.0), rng.uniform(0.0, 2.0 * np.pi)
        path += np.sin(2.0 * np.pi * cycles * progress + phase)[:, None] * rng.normal(0.0, 0.006, 3)
    return path


# ---------------------------------------------------------------------------------------------- the env
class WamCircleEnv(EpisodicEnv):
    """Wrist-circle tracking with a 7-DoF Barrett WAM (Colomé & Torras, Dual REPS, Sec. III-C).

    One ``step`` is one 20 s motion: the action θ sets the joint-space DMP weights
    ``w = w0 + scale ⊙ θ``, where ``w0`` is the least-squares fit of the demonstration, so **θ = 0 replays
    the demonstration**. ``scale`` makes a unit θ_i move the wrist by ``wrist_scale`` = 3 cm at the peak of
    its Gaussian, whichever of joints 1–4 it drives (joints 5–7, which cannot move the wrist centre, by
    ``joint_scale`` rad). N(0, I) then bends the wrist path by 13 cm at its worst point on average (the
    demonstration is 4 cm off at worst), the scale at which REPS learned fastest among 2–6 cm; and it
    stays within the joint limits: every one of 5000 rollouts of N(0, I) did, 99.98 % of N(0, 4 I).

    ## Action Space

    | Index            | Meaning                                                   | Range    |
    |------------------|-----------------------------------------------------------|----------|
    | 12·j … 12·j + 11 | offsets of the 12 DMP weights of joint j+1 (j = 0 … 6)    | [−8, 8]  |

    ``Box(-action_bound, action_bound, (84,), float32)``, Gaussians equally spaced in time. Joints 5–7 do
    not move the wrist centre; their 36 parameters only change the acceleration penalty.

    ## Observation Space

    ``Box(-1, 1, (1,), float32)``, always 0: the task has no context (parameter-space episodic RL).

    ## Reward

    | Term                            | Formula                                     | Unit          |
    |---------------------------------|---------------------------------------------|---------------|
    | ``tracking_error``              | (1/T) Σ_k ‖p_k − c_k‖                       | m             |
    | ``acceleration_penalty``        | ``acceleration_weight`` · (1/T) Σ_k ‖q̈_k‖²  | m (weighted)  |
    | ``reward``                      | −(tracking_error + acceleration_penalty)    |               |

    p_k is the wrist centre at sample k (every 50 ms, T = 401 samples); c_k its reference point: the
    radial projection, onto the circle best fitting the demonstration's wrist path, of the
    demonstration's own point k (point-to-point, as in the paper: timing along the circle is fixed). q̈ are
    the DMP's joint accelerations (rad/s²); the default weight 0.1 m·s⁴/rad² is :data:`ACCELERATION_WEIGHT`.
    At θ = 0 the reward is exactly the demonstration's cost (:attr:`demonstration_cost`).

    ## Joint limits

    The WAM stops at its joint limits, so positions beyond them are clipped before the wrist is computed
    (the acceleration penalty uses the commanded DMP accelerations). Such rollouts are flagged:
    ``within_limits`` is False and ``limit_excess`` is the largest overshoot (rad). No extra penalty is
    added: a clipped joint already drags the wrist off the circle.

    ## Arguments

    ``demo_seed`` (which synthetic demonstration, see :func:`make_demonstration`); ``wrist_scale`` (m of
    wrist motion per unit θ at a Gaussian's peak, joints 1–4); ``joint_scale`` (rad per unit θ at a
    Gaussian's peak, joints 5–7); ``acceleration_weight``; ``action_bound``; ``info_paths`` (add the wrist
    paths ``(T, 3)`` to ``info``).

    Rollouts have no randomness (a rollout depends only on θ); ``reset(seed=...)`` seeds
    ``self.np_random`` as Gymnasium requires.

    ## Info

    ``tracking_error`` (m), ``acceleration_penalty``, ``mean_squared_acceleration`` ((rad/s²)²),
    ``max_deviation`` (m, worst point), ``within_limits`` (bool), ``limit_excess`` (rad),
    ``wrist_path`` (if ``info_paths=True``).

    ## Version History

    * v0: initial version (dreps-gym 0.1.0): the paper's circle task, an 84-parameter DMP of the WAM.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        demo_seed: int = 0,
        wrist_scale: float = 0.03,
        joint_scale: float = 0.03,
        acceleration_weight: float = ACCELERATION_WEIGHT,
        action_bound: float = 8.0,
        info_paths: bool = False,
    ) -> None:
        super().__init__(render_mode)
        self.demo_seed = check_count(demo_seed, "demo_seed", 0)
        self.wrist_scale = checks.real("wrist_scale", wrist_scale, 0.0, MAX_WRIST_SCALE, strict_low=True)
        self.joint_scale = checks.real("joint_scale", joint_scale, 0.0, MAX_JOINT_SCALE, strict_low=True)
        self.acceleration_weight = checks.real("acceleration_weight", acceleration_weight, 0.0, 1e6)
        action_bound = checks.real("action_bound", action_bound, 0.0, 1e3, strict_low=True)
        self.info_paths = checks.flag("info_paths", info_paths)
        self.action_space = spaces.Box(
            -action_bound, action_bound, shape=(N_JOINTS * N_BASIS,), dtype=np.float32
        )
        self.demonstration = make_demonstration(self.demo_seed)
        self._setup_dmp()
        self._setup_reference()
        self._setup_scale()
        self._sim: BulletSim | None = None
        self._robot: WamRobot | None = None
        self._last_joints: np.ndarray | None = None
        self._last_path: np.ndarray | None = None

    # ------------------------------------------------------------------ set-up
    def _setup_dmp(self) -> None:
        """The DMP and its weights ``w0`` fitted to the recording (start and goal are the recording's)."""
        self.dmp = DMP(
            n_dofs=N_JOINTS,
            n_basis=N_BASIS,
            execution_time=MOTION_TIME,
            dt=SAMPLE_DT,
            alpha_z=DMP_ALPHA_Z,
            overlap=DMP_OVERLAP,
        )
        recording = self.demonstration.joints
        self.base_weights = self.dmp.fit(recording, dt=1.0 / RECORDING_RATE)
        self.start_joints, self.goal_joints = recording[0].copy(), recording[-1].copy()

    def _setup_reference(self) -> None:
        """The demonstration as the DMP replays it (θ = 0), the circle fitting it and the targets c_k."""
        replay = self.dmp.rollout(self.base_weights, self.start_joints, self.goal_joints)
        self.demo_joints = replay.positions[0]
        self.demo_path = wrist_positions(self.demo_joints)
        self.circle = fit_circle(self.demo_path)
        self.reference_points = self.circle.radial_projection(self.demo_path)

    def _setup_scale(self) -> None:
        """``weight_scale`` ``(7, 12)``: a unit θ moves the wrist by ``wrist_scale`` m at its Gaussian's peak.

        Joint j moves the wrist by about ``lever[j]`` m per rad (RMS over the demonstration of the wrist
        Jacobian's column), so the shoulder joints, with the longest lever, get the smallest angles. This
        equalises how much each parameter matters; the plain "``joint_scale`` rad for everyone" would let
        the shoulder dominate exploration and leave the elbow's corrections unexplored. Joints 5–7 cannot
        move the wrist centre (lever 0) and explore ``joint_scale`` rad.
        """
        kinematics = WamKinematics(tool_length=-DH_D[-1])  # its "tool tip" is the wrist centre
        linear = kinematics.jacobian(self.demo_joints)[:, :3, :]
        self.lever = np.sqrt(np.mean(np.sum(linear**2, axis=1), axis=0))
        moves_wrist = self.lever > 1e-9
        radians = np.where(
            moves_wrist, self.wrist_scale / np.where(moves_wrist, self.lever, 1.0), self.joint_scale
        )
        peak = np.max(np.abs(self.dmp.position_basis()), axis=0)
        self.weight_scale = radians[:, None] / peak[None, :]

    @property
    def demonstration_cost(self) -> float:
        """Cost of the demonstration computed from its geometry: mean distance of its wrist points to the
        fitted circle plus the weighted mean squared acceleration of its DMP replay."""
        replay = self.dmp.rollout(self.base_weights, self.start_joints, self.goal_joints)
        squared_acceleration = np.mean(np.sum(replay.accelerations[0] ** 2, axis=1))
        return float(
            np.mean(self.circle.distance(self.demo_path)) + self.acceleration_weight * squared_acceleration
        )

    # ------------------------------------------------------------------ the rollout
    def weights(self, thetas: np.ndarray) -> np.ndarray:
        """DMP weights ``(n, 7, 12)`` of parameters ``(n, 84)``: ``w0 + scale ⊙ θ``."""
        thetas = np.asarray(thetas, dtype=np.float64).reshape(-1, N_JOINTS, N_BASIS)
        return self.base_weights + self.weight_scale * thetas

    def joint_trajectories(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded joint positions and accelerations, each ``(n, T, 7)``, of parameters ``(n, 84)``."""
        rollout = self.dmp.rollout(self.weights(thetas), self.start_joints, self.goal_joints)
        return rollout.positions, rollout.accelerations

    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        commanded, accelerations = self.joint_trajectories(thetas)
        joints = np.clip(commanded, JOINT_LOWER, JOINT_UPPER)
        excess = np.max(np.abs(commanded - joints), axis=(1, 2))
        path = wrist_positions(joints)
        deviation = np.linalg.norm(path - self.reference_points, axis=2)
        tracking = deviation.mean(axis=1)
        squared_acceleration = np.einsum("ntj,ntj->n", accelerations, accelerations) / accelerations.shape[1]
        penalty = self.acceleration_weight * squared_acceleration
        info: BatchInfo = {
            "tracking_error": tracking,
            "acceleration_penalty": penalty,
            "mean_squared_acceleration": squared_acceleration,
            "max_deviation": deviation.max(axis=1),
            "within_limits": excess == 0.0,
            "limit_excess": excess,
        }
        if self.info_paths:
            info["wrist_path"] = path
        self._last_joints, self._last_path = joints[-1], path[-1]
        return -(tracking + penalty), info

    # ------------------------------------------------------------------ rendering and clean-up
    def render(self) -> np.ndarray | None:
        """Side view (PyBullet TinyRenderer): the arm at the end of the last rollout (of the
        demonstration before any), the fitted circle in green and the last wrist path in orange."""
        self.ensure_open("render")
        if self.render_mode is None:
            return None
        joints = self.demo_joints if self._last_joints is None else self._last_joints
        return self._frame(joints[-1], self._last_path, 320, 240)

    def _render_trajectory(
        self, thetas: np.ndarray, n_frames: int, width: int, height: int
    ) -> list[np.ndarray]:
        """``n_frames`` RGB frames ``(height, width, 3)`` of the 20 s motion of ``theta``, evenly spaced in
        time: the arm posed at the (limit-clipped) joints of that instant, the fitted circle in green and
        the wrist path so far in orange. Needs no ``render_mode``; does not change what ``render`` shows."""
        commanded, _ = self.joint_trajectories(thetas)
        joints = np.clip(commanded[0], JOINT_LOWER, JOINT_UPPER)
        path = wrist_positions(joints)
        samples = np.linspace(0, len(joints) - 1, n_frames).round().astype(int)
        return [self._frame(joints[k], path[: k + 1], width, height) for k in samples]

    def _frame(
        self, joints: np.ndarray, wrist_path: np.ndarray | None, width: int, height: int
    ) -> np.ndarray:
        """The arm at ``joints`` from the side-front camera, the circle and (if any) a wrist path drawn on."""
        sim, robot = self._simulation()
        robot.reset_joints(joints)
        image, to_ndc = self._camera_image(sim, width, height)
        _draw_polyline_3d(image, to_ndc, self.circle.points(np.linspace(0, 2 * np.pi, 721)), (40, 170, 60))
        if wrist_path is not None and len(wrist_path) > 1:
            _draw_polyline_3d(image, to_ndc, wrist_path, (230, 120, 20))
        return image

    def _simulation(self) -> tuple[BulletSim, WamRobot]:
        if self._sim is None or self._robot is None:
            from envs.wam import sim as bullet

            sim = bullet.BulletSim()
            try:
                self._robot = bullet.WamRobot(sim)
            except Exception:
                sim.close()
                raise
            self._sim = sim
        return self._sim, self._robot

    def _camera_image(self, sim: BulletSim, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """An RGB image ``(height, width, 3)`` from the side-front, and the world → NDC matrix."""
        target = 0.5 * (self.circle.center + np.array([0.0, 0.0, 0.4]))  # between the base and the circle
        return sim.render_perspective(target + np.array([0.9, -1.05, 0.3]), target, width, height)

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
        self._sim = self._robot = None
        super().close()


def _draw_polyline_3d(
    image: np.ndarray, to_ndc: np.ndarray, points: np.ndarray, color: tuple[int, int, int]
) -> None:
    """Paint world points ``(m, 3)`` (densified to ≤ 1 mm steps) into ``image`` in place."""
    pts = np.asarray(points, dtype=np.float64)
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    s = np.linspace(0.0, cumulative[-1], max(2, int(cumulative[-1] * 1000)))
    dense = np.stack([np.interp(s, cumulative, pts[:, k]) for k in range(3)], axis=1)
    ndc = np.concatenate([dense, np.ones((len(dense), 1))], axis=1) @ to_ndc.T
    ndc = ndc[:, :2] / ndc[:, 3:4]
    height, width = image.shape[:2]
    cols = np.round((ndc[:, 0] + 1.0) / 2.0 * width - 0.5).astype(int)
    rows = np.round((1.0 - ndc[:, 1]) / 2.0 * height - 0.5).astype(int)
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    image[rows[inside], cols[inside]] = color
