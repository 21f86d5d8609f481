"""``dreps_gym/WamBottles-v0``: the Barrett WAM must weave an S between two bottles (paper Sec. III-B).

The tool, pointing down at a fixed height, follows a 2-D DMP path from a start to a goal; two bottles
stand on the straight line between them. The policy parameters are the DMP weights (10 Gaussians per
DoF, 20 parameters). The reward punishes knocked bottles, path length and — with eq. (14) — failing to
pass the bottles on opposite sides, which is what makes the task multi-modal: straight-ish paths that
knock bottles, paths around both bottles on one side, and the wanted S paths between them (Fig. 10).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError

from dreps_gym.validation import check_count
from envs import checks
from envs.dmp import DMP
from envs.episodic import BatchInfo, EpisodicEnv
from envs.wam.geometry import BOTTLE_RGBA, DOWN_RGBA, BottleLayout, make_layout
from envs.wam.model import TOOL_LENGTH, WamKinematics

if TYPE_CHECKING:  # PyBullet is imported only when the pybullet backend is built
    from envs.wam.sim import BottleScene, BulletSim, WamRobot

#: Reward weights of the paper's eq. (13)/(14).
BOTTLE_PENALTY = 2.0
LENGTH_PENALTY = 0.15
NOT_CROSSED_PENALTY = 4.0
REWARDS = ("paper13", "paper14")
BACKENDS = ("pybullet", "kinematic")
#: Gaussians per axis of the DMP path (the paper's 10: 20 parameters); ``n_basis`` changes it.
N_BASIS = 10
#: Largest accepted ``n_basis``: beyond it neighbouring Gaussians of the 2 s path overlap completely.
MAX_BASIS = 100
#: Sampling interval of the DMP path (s); the physics step must divide it.
PATH_DT = 0.01
#: Largest accepted ``along_scale``/``lateral_scale`` (m per unit θ): 1 m already exceeds the arm's reach.
MAX_SCALE = 1.0
#: Largest accepted ``action_bound`` and ``motion_time`` / ``settle_time`` (s): sanity limits that keep
#: ``scale · bound`` and the number of physics steps finite and small.
MAX_ACTION_BOUND = 1e3
MAX_MOTION_TIME = 60.0
#: Camera of :meth:`WamBottlesEnv.render_trajectory`: offset of the eye from the table centre (m).
CAMERA_OFFSET = np.array([0.7, -0.35, 0.9])
#: A joint configuration with the tool pointing down in front of the robot: the IK seed and rest posture.
REST_JOINTS = np.array([0.0, 0.98, 0.0, 2.25, 0.0, -0.09, 0.0])


@dataclass(frozen=True)
class PathJudgement:
    """What the geometry alone says about a batch of paths (task-frame coordinates)."""

    length: np.ndarray  # (n,) metres
    sides: np.ndarray  # (n, n_bottles) −1 / 0 / +1: side of the start–goal line when passing each bottle
    crossed: np.ndarray  # (n,) bool: the bottles were passed on opposite sides
    discs_hit: np.ndarray  # (n, n_bottles) bool: the tool's disc touched a bottle's disc


class WamBottlesEnv(EpisodicEnv):
    """Bottle avoidance with a 7-DoF Barrett WAM (Colomé & Torras, Dual REPS, Sec. III-B).

    One ``step`` is one whole motion: the action θ sets the DMP weights ``w = w0 + scale ⊙ θ``; the tool
    tip follows the DMP path at a fixed height with the tool pointing down (IK + joint position control);
    after the motion and a settle time, a bottle is *down* if it tilts more than 45° or has moved more
    than its radius.

    ## Action Space

    | Index   | Meaning                                                                 | Range    |
    |---------|-------------------------------------------------------------------------|----------|
    | 0 – 9   | normalised weights of the DMP DoF *along* the start → goal line          | [−5, 5]  |
    | 10 – 19 | normalised weights of the DMP DoF *across* the line (+ = towards robot) | [−5, 5]  |

    ``Box(-action_bound, action_bound, (20,), float32)``. θ = 0 is the straight line start → goal (which
    knocks both bottles). ``scale`` normalises each Gaussian's peak effect on the path to
    ``along_scale`` / ``lateral_scale`` metres, so that the initial policy N(0, I) already produces all
    three kinds of solution (knocking, around both on one side, S between them).

    ## Observation Space

    ``Box(-1, 1, (1,), float32)``, always 0: the task has no context (parameter-space episodic RL).

    ## Reward

    | ``reward``              | Formula                                    | Paper    |
    |-------------------------|--------------------------------------------|----------|
    | ``"paper14"`` (default) | −2·N_down − 0.15·L[m] − 4·I_not_crossed    | eq. (14) |
    | ``"paper13"``           | −2·N_down − 0.15·L[m]                      | eq. (13) |

    L is the length of the commanded tool path (the straight line is 0.7 m). *Crossed* means the path
    passes the two bottles on opposite sides of the start–goal line: the sign of the lateral offset where
    the path first reaches each bottle's position along the line (a path that never gets there has not
    crossed). ``success`` = crossed and nothing knocked; with eq. (14) that is exactly reward > −1 (the
    blue solutions of Fig. 10), knocking one bottle while crossing gives about −2.2 (magenta), and not
    crossing < −4.

    ## Backends

    * ``"pybullet"`` (default): PyBullet physics decides which bottles fall (robot, table, dynamic bottles).
    * ``"kinematic"``: the same geometry without physics: a bottle is down when the path comes closer to
      it than bottle radius + tool radius (the expanded bottles of Fig. 10). Batched numpy, for sweeps.

    Both judge length and crossing on the commanded path — the executed one follows it to < 1 mm, but
    that noise alone would make the straight line "cross" at random — so they differ only where physics
    does: a grazing touch that does not topple a bottle, or a bottle falling onto the other.

    ## Arguments

    ``reward``, ``backend`` (above); ``along_scale``/``lateral_scale`` (m of path change per unit of
    θ at each Gaussian's peak); ``action_bound``; ``motion_time`` (s, DMP duration, sampled every 10 ms);
    ``settle_time`` (s of physics after the motion before bottles are judged); ``physics_time_step`` (s);
    ``info_paths`` (add the commanded paths to ``info``); ``layout`` (a :class:`BottleLayout`, or a
    mapping of its fields, e.g. ``{"bottle_fractions": [0.42, 0.58]}`` from a YAML config); ``n_basis``
    (Gaussians per axis, default the paper's 10: the task has 2·n_basis parameters).

    The task has no randomness: every PyBullet rollout starts from the same saved snapshot, so a rollout
    depends only on θ (not on the seed, nor on what ran before); ``reset(seed=...)`` seeds
    ``self.np_random`` as Gymnasium requires.

    ## Info

    ``bottles_down`` (int), ``bottle_down`` (bool per bottle), ``crossed`` (bool), ``length`` (m),
    ``success`` (bool), ``sides`` (per bottle), ``tracking_error`` (m, max tip deviation; pybullet only),
    ``path`` (commanded tip path, world xy, if ``info_paths=True``).

    ## Version History

    * v0: initial version (dreps-gym 0.1.0): the paper's bottle task on the 7-DoF WAM, eq. (13)/(14)
      rewards, with the PyBullet and the kinematic backends.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        reward: str = "paper14",
        backend: str = "pybullet",
        along_scale: float = 0.03,
        lateral_scale: float = 0.06,
        action_bound: float = 5.0,
        motion_time: float = 2.0,
        settle_time: float = 0.5,
        physics_time_step: float = 0.01,
        info_paths: bool = False,
        layout: BottleLayout | Mapping[str, Any] | None = None,
        n_basis: int = N_BASIS,
    ) -> None:
        super().__init__(render_mode)
        self.n_basis = check_count(n_basis, "n_basis", 2, MAX_BASIS)
        self.reward_kind = checks.choice("reward", reward, REWARDS)
        self.backend = checks.choice("backend", backend, BACKENDS)
        along_scale = checks.real("along_scale", along_scale, 0.0, MAX_SCALE)
        lateral_scale = checks.real("lateral_scale", lateral_scale, 0.0, MAX_SCALE)
        action_bound = checks.real("action_bound", action_bound, 0.0, MAX_ACTION_BOUND, strict_low=True)
        self.motion_time = checks.real("motion_time", motion_time, 0.0, MAX_MOTION_TIME, strict_low=True)
        if abs(self.motion_time / PATH_DT - round(self.motion_time / PATH_DT)) > 1e-6:
            raise ValueError(
                f"motion_time must be a multiple of the path's {PATH_DT} s sampling, got {motion_time}"
            )
        self.settle_time = checks.real("settle_time", settle_time, 0.0, MAX_MOTION_TIME)
        self.physics_time_step = checks.real(
            "physics_time_step", physics_time_step, 0.0, PATH_DT, strict_low=True
        )
        steps_per_sample = PATH_DT / self.physics_time_step
        if abs(steps_per_sample - round(steps_per_sample)) > 1e-9:
            raise ValueError(
                f"physics_time_step must divide the path's {PATH_DT} s sampling, got {physics_time_step}"
            )
        self.info_paths = checks.flag("info_paths", info_paths)
        self.layout = make_layout(layout)
        shape = (2 * self.n_basis,)
        self.action_space = spaces.Box(-action_bound, action_bound, shape=shape, dtype=np.float32)
        self._setup_task_frame()
        self._setup_dmp(along_scale, lateral_scale)
        self.kinematics = WamKinematics(tool_length=TOOL_LENGTH)
        self._sim: BulletSim | None = None
        self._robot: WamRobot | None = None
        self._scene: BottleScene | None = None
        self._last_paths: np.ndarray | None = None
        self._last_down: np.ndarray | None = None
        if backend == "pybullet":
            self._build_simulation()

    # ------------------------------------------------------------------ set-up
    def _setup_task_frame(self) -> None:
        """Task frame: origin at the start, u along start → goal, v to the left of it (towards the robot)."""
        start, goal = np.asarray(self.layout.start, float), np.asarray(self.layout.goal, float)
        self.origin = start
        self.line_length = float(np.linalg.norm(goal - start))
        self.u_axis = (goal - start) / self.line_length
        self.v_axis = np.array([-self.u_axis[1], self.u_axis[0]])
        self._task_to_world = np.stack([self.u_axis, self.v_axis], axis=1)  # columns: u and v in world
        self.bottles_uv = self.to_task(self.layout.bottle_positions)
        self.hit_radius = self.layout.bottle_radius + self.layout.tool_radius

    def _setup_dmp(self, along_scale: float, lateral_scale: float) -> None:
        """DMP with θ = 0 ↦ a minimum-jerk straight line, and per-weight scales equalising their effect."""
        self.dmp = DMP(n_dofs=2, n_basis=self.n_basis, execution_time=self.motion_time, dt=PATH_DT)
        s = np.linspace(0.0, 1.0, len(self.dmp.times))
        progress = 10 * s**3 - 15 * s**4 + 6 * s**5
        demo = np.stack([self.line_length * progress, np.zeros_like(s)], axis=1)
        self.base_weights = self.dmp.fit(demo, dt=self.dmp.dt)
        self.base_weights[1] = 0.0  # exactly: the lateral DoF of the straight line never moves
        peak = np.max(np.abs(self.dmp.position_basis()), axis=0)
        self.weight_scale = np.stack([along_scale / peak, lateral_scale / peak])
        self.start_uv, self.goal_uv = np.zeros(2), np.array([self.line_length, 0.0])

    def _build_simulation(self) -> None:
        from envs.wam import sim as bullet

        sim = bullet.BulletSim(time_step=self.physics_time_step)
        try:
            self._robot = bullet.WamRobot(sim)
            self._scene = bullet.BottleScene(sim, self.layout)
            self._start_joints = self._solve_ik(self.to_world(self.start_uv[None]))[0]
            self._robot.reset_joints(self._start_joints)
            self._scene.reset()
            sim.step(20)  # let the bottles settle on the table once, then snapshot
            sim.save()
        except Exception:
            sim.close()
            raise
        self._sim = sim

    # ------------------------------------------------------------------ coordinates and paths
    def to_task(self, xy: np.ndarray) -> np.ndarray:
        """World xy ``(..., 2)`` → task (u, v)."""
        return (np.asarray(xy, dtype=np.float64) - self.origin) @ self._task_to_world

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Task (u, v) ``(..., 2)`` → world xy."""
        return np.asarray(uv, dtype=np.float64) @ self._task_to_world.T + self.origin

    def weights(self, thetas: np.ndarray) -> np.ndarray:
        """DMP weights ``(n, 2, 10)`` of normalised parameters ``(n, 20)``: ``w0 + scale ⊙ θ``."""
        thetas = np.asarray(thetas, dtype=np.float64).reshape(-1, 2, self.n_basis)
        return self.base_weights + self.weight_scale * thetas

    def paths(self, thetas: np.ndarray) -> np.ndarray:
        """Commanded tool paths in task coordinates, ``(n, T, 2)``: DMP paths clipped to the reach.

        Clipping keeps both backends on paths the arm can really follow; a DMP excursion beyond the
        reach becomes a stretch along its border.
        """
        uv = self.dmp.positions(self.weights(thetas), self.start_uv, self.goal_uv)
        world = self.to_world(uv)
        radius = np.sqrt(np.einsum("ntk,ntk->nt", world, world))[..., None]
        low, high = self.layout.reach
        if np.all((radius >= low) & (radius <= high) & (world[..., :1] >= self.layout.front)):
            return uv
        world[..., 0] = np.maximum(world[..., 0], self.layout.front)
        radius = np.linalg.norm(world, axis=-1, keepdims=True)
        clipped = world * (np.clip(radius, low, high) / np.maximum(radius, 1e-12))
        return self.to_task(clipped)

    def judge_paths(self, paths_uv: np.ndarray) -> PathJudgement:
        """Length, passing sides, crossing and disc contacts of paths ``(n, T, 2)`` — batched geometry."""
        steps = np.diff(paths_uv, axis=1)
        length = np.linalg.norm(steps, axis=2).sum(axis=1)
        sides = np.stack([_passing_side(paths_uv, u) for u in self.bottles_uv[:, 0]], axis=1)
        crossed = np.any(sides[:, :, None] * sides[:, None, :] < 0, axis=(1, 2))
        distances = np.stack([_segment_distance(paths_uv, c) for c in self.bottles_uv], axis=1)
        return PathJudgement(length, sides, crossed, distances < self.hit_radius)

    # ------------------------------------------------------------------ the rollout
    def _evaluate_batch(self, thetas: np.ndarray) -> tuple[np.ndarray, BatchInfo]:
        paths_uv = self.paths(thetas)
        judged = self.judge_paths(paths_uv)
        info: BatchInfo = {}
        if self.backend == "kinematic":
            down = judged.discs_hit
            executed = self.to_world(paths_uv[-1:])
        else:
            down, executed, tracking = self._simulate_batch(paths_uv)
            info["tracking_error"] = tracking
        n_down = down.sum(axis=1)
        rewards = -BOTTLE_PENALTY * n_down - LENGTH_PENALTY * judged.length
        if self.reward_kind == "paper14":
            rewards = rewards - NOT_CROSSED_PENALTY * (~judged.crossed)
        info.update(
            bottles_down=n_down.astype(np.int64),
            bottle_down=down,
            crossed=judged.crossed,
            length=judged.length,
            success=(n_down == 0) & judged.crossed,
            sides=judged.sides,
        )
        if self.info_paths:
            info["path"] = self.to_world(paths_uv)
        self._last_paths, self._last_down = executed, down
        return rewards, info

    def _solve_ik(self, targets_xy: np.ndarray) -> np.ndarray:
        """Joints ``(m, 7)`` putting the tool tip at ``targets_xy`` (tool down, at the fixed height)."""
        targets = np.concatenate([targets_xy, np.full((len(targets_xy), 1), self.layout.tool_height)], axis=1)
        # Seeding the base yaw towards each target leaves IK a small, well-conditioned correction.
        seeds = np.tile(REST_JOINTS, (len(targets), 1))
        seeds[:, 0] = np.arctan2(targets[:, 1], targets[:, 0])
        return self.kinematics.inverse(targets, seeds, rest_joints=seeds, iterations=12).joints

    def _key_joints(self, paths_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Times ``(K,)`` and joints ``(n, K, 7)`` of every 2nd path point (IK for the batch at once)."""
        n, T, _ = paths_uv.shape
        keyframes = np.arange(0, T, 2)
        if keyframes[-1] != T - 1:
            keyframes = np.append(keyframes, T - 1)
        world = self.to_world(paths_uv)
        joints = self._solve_ik(world[:, keyframes].reshape(-1, 2)).reshape(n, len(keyframes), 7)
        return self.dmp.times[keyframes], joints

    def _simulate_batch(self, paths_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run every path in PyBullet, one after the other from the same saved start state."""
        n = len(paths_uv)
        world = self.to_world(paths_uv)
        key_times, joints = self._key_joints(paths_uv)
        down = np.zeros((n, len(self.bottles_uv)), dtype=bool)
        executed = np.empty_like(world)
        tracking = np.empty(n)
        for k in range(n):
            down[k], executed[k] = self._simulate_one(key_times, joints[k])
            tracking[k] = np.max(np.linalg.norm(executed[k] - world[k], axis=1))
        return down, executed, tracking

    def _simulate_one(
        self,
        key_times: np.ndarray,
        key_joints: np.ndarray,
        on_step: Callable[[int], None] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One physics rollout from the saved start state; returns (bottles down, executed tip xy).

        ``on_step(i)`` is called after physics step ``i`` (motion and settling), e.g. to take a frame.
        """
        sim, robot, scene = self._sim, self._robot, self._scene
        if sim is None or robot is None or scene is None:
            raise ClosedEnvironmentError("the PyBullet backend is closed")
        sim.restore()
        h = sim.time_step
        n_motion = round(self.motion_time / h)
        record_every = round(self.dmp.dt / h)
        # With velocity feed-forward the motors land one step ahead of the position target, so step i is
        # given the target of its start time (measured: 0.4 mm instead of 7 mm tracking error at 100 Hz).
        times = np.arange(0, n_motion) * h
        targets = np.stack([np.interp(times, key_times, key_joints[:, j]) for j in range(7)], axis=1)
        velocities = np.gradient(targets, h, axis=0)
        tip = [robot.tip_position()[:2]]
        for i in range(n_motion):
            robot.command(targets[i], velocities[i])
            sim.step()
            if (i + 1) % record_every == 0:
                tip.append(robot.tip_position()[:2])
            if on_step is not None:
                on_step(i)
        robot.command(targets[-1], np.zeros(7))
        n_settle = round(self.settle_time / h)
        if on_step is None:
            sim.step(n_settle)
        for i in range(n_motion, n_motion + n_settle) if on_step is not None else ():
            sim.step()
            on_step(i)
        return scene.bottles_down(), np.asarray(tip)

    # ------------------------------------------------------------------ motion replay
    def _render_trajectory(
        self, thetas: np.ndarray, n_frames: int, width: int, height: int
    ) -> list[np.ndarray]:
        """``n_frames`` RGB frames ``(height, width, 3)`` of the motion of ``theta``, evenly spaced in time,
        from a camera in front of the table (PyBullet TinyRenderer; works without ``render_mode``).

        The start–goal line is drawn in dark grey and the commanded tool path in orange.
        ``"pybullet"`` backend: the frames are the physics rollout itself (the one ``step`` runs: same
        start snapshot, same result), so bottles fall as physics makes them. ``"kinematic"`` backend: the arm
        follows the commanded path by IK with no dynamics, and a bottle turns red from the moment the
        tool's disc touches it — exactly what that backend counts as down. (A kinematic-backend env opens
        its own PyBullet client for this, once; ``close`` frees it.)
        """
        paths_uv = self.paths(thetas)
        key_times, key_joints = self._key_joints(paths_uv)
        world_path = self.to_world(paths_uv[0])
        if self._sim is None:
            self._build_simulation()
        frames: list[np.ndarray] = []

        def take(_: int = 0) -> None:
            frames.append(self._motion_frame(world_path, width, height))

        if self.backend == "pybullet":
            n_steps = round((self.motion_time + self.settle_time) / self.physics_time_step)
            wanted = set(np.linspace(0, n_steps - 1, n_frames).round().astype(int).tolist())
            self._simulate_one(key_times, key_joints[0], on_step=lambda i: take() if i in wanted else None)
        else:
            self._kinematic_motion(paths_uv[0], key_times, key_joints[0], n_frames, take)
        return frames

    def _kinematic_motion(
        self,
        path_uv: np.ndarray,
        key_times: np.ndarray,
        key_joints: np.ndarray,
        n_frames: int,
        take: Callable[[], None],
    ) -> None:
        """Pose the arm along the path by IK (no physics); a bottle turns red once the tool's disc hits it."""
        assert self._sim is not None and self._robot is not None and self._scene is not None
        self._sim.restore()
        distances = np.stack([np.linalg.norm(path_uv - c, axis=1) for c in self.bottles_uv], axis=1)
        hit_index = np.where(distances < self.hit_radius, np.arange(len(path_uv))[:, None], len(path_uv))
        first_hit = hit_index.min(axis=0)
        for t in np.linspace(0.0, self.motion_time, n_frames):
            self._robot.reset_joints(np.array([np.interp(t, key_times, key_joints[:, j]) for j in range(7)]))
            sample = round(t / self.dmp.dt)
            for body, hit in zip(self._scene.bottles, first_hit, strict=True):
                colour = DOWN_RGBA if sample >= hit else BOTTLE_RGBA
                self._sim.client.changeVisualShape(body, -1, rgbaColor=colour)
            take()
        for body in self._scene.bottles:
            self._sim.client.changeVisualShape(body, -1, rgbaColor=BOTTLE_RGBA)

    def _motion_frame(self, world_path: np.ndarray, width: int, height: int) -> np.ndarray:
        """One frame from the front-side camera with the start–goal line and the commanded path drawn on."""
        assert self._sim is not None
        target = np.array([*self.layout.table_center, 0.1])
        image, to_ndc = self._sim.render_perspective(target + CAMERA_OFFSET, target, width, height)
        line = self.to_world(np.array([self.start_uv, self.goal_uv]))
        _draw_polyline(image, to_ndc, line, self.layout.tool_height, (40, 40, 40), radius=0)
        _draw_polyline(image, to_ndc, world_path, self.layout.tool_height, (230, 120, 20), radius=0)
        return image

    # ------------------------------------------------------------------ rendering and clean-up
    def render(self) -> np.ndarray | None:
        """Top view: table, bottles (red when down), the start–goal line and the last executed path."""
        self.ensure_open("render")
        if self.render_mode is None:
            return None
        width, height, view_width = 320, 400, 1.0
        center = np.asarray(self.layout.table_center)
        if self._sim is not None:
            image, to_ndc = self._sim.render_top_view(center, width, height, view_width)
        else:
            image, to_ndc = self._kinematic_top_view(center, width, height, view_width)
        line = self.to_world(np.array([self.start_uv, self.goal_uv]))
        _draw_polyline(image, to_ndc, line, self.layout.tool_height, (40, 40, 40), radius=0)
        if self._last_paths is not None:
            path = self._last_paths[-1]
            _draw_polyline(image, to_ndc, path, self.layout.tool_height, (230, 120, 20), radius=1)
        return image

    def _kinematic_top_view(
        self, center: np.ndarray, width: int, height: int, view_width: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The same top view as the PyBullet camera, drawn in numpy (no simulator in this backend).

        Bottles are blue discs (red when the last path knocked them), ringed by the tool-expanded radius.
        """
        scale = width / view_width
        # World -> normalised device coordinates, orthographic: +y to the right, +x downwards.
        to_ndc = np.zeros((4, 4))
        to_ndc[0, 1] = 2.0 * scale / width
        to_ndc[0, 3] = -2.0 * scale * center[1] / width
        to_ndc[1, 0] = -2.0 * scale / height
        to_ndc[1, 3] = 2.0 * scale * center[0] / height
        to_ndc[3, 3] = 1.0
        image = np.full((height, width, 3), (184, 143, 97), dtype=np.uint8)
        rows, cols = np.mgrid[0:height, 0:width]
        world_x = center[0] + (rows + 0.5 - height / 2) / scale
        world_y = center[1] + (cols + 0.5 - width / 2) / scale
        down = self._last_down[-1] if self._last_down is not None else np.zeros(len(self.bottles_uv), bool)
        for xy, is_down in zip(self.layout.bottle_positions, down, strict=True):
            distance = np.hypot(world_x - xy[0], world_y - xy[1])
            image[(distance <= self.hit_radius) & (distance > self.hit_radius - 1.5 / scale)] = (90, 90, 90)
            image[distance <= self.layout.bottle_radius] = (210, 40, 40) if is_down else (50, 115, 230)
        return image, to_ndc

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
        self._sim = self._robot = self._scene = None
        super().close()


def _draw_polyline(
    image: np.ndarray,
    to_ndc: np.ndarray,
    points_xy: np.ndarray,
    z: float,
    color: tuple[int, int, int],
    radius: int,
) -> None:
    """Paint a world-space polyline (at height ``z``) into ``image`` in place, via a world → NDC matrix."""
    points = np.asarray(points_xy, dtype=np.float64)
    steps = max(2, int(np.ceil(np.abs(np.diff(points, axis=0)).sum() * 2000)))
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.linspace(0.0, cumulative[-1], steps)
    dense = np.stack([np.interp(s, cumulative, points[:, k]) for k in range(2)], axis=1)
    homogeneous = np.concatenate([dense, np.full((len(dense), 1), z), np.ones((len(dense), 1))], axis=1)
    ndc = homogeneous @ to_ndc.T
    ndc = ndc[:, :2] / ndc[:, 3:4]
    height, width = image.shape[:2]
    cols = np.round((ndc[:, 0] + 1.0) / 2.0 * width - 0.5).astype(int)
    rows = np.round((1.0 - ndc[:, 1]) / 2.0 * height - 0.5).astype(int)
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            r, c = rows + dr, cols + dc
            inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
            image[r[inside], c[inside]] = color


def _passing_side(paths_uv: np.ndarray, u_bottle: float) -> np.ndarray:
    """Sign of v where each path first reaches ``u = u_bottle`` (interpolated); 0 if it never gets there."""
    u, v = paths_uv[:, :, 0], paths_uv[:, :, 1]
    reach = (u[:, :-1] < u_bottle) & (u[:, 1:] >= u_bottle)
    reached = reach.any(axis=1)
    k = np.argmax(reach, axis=1)
    rows = np.arange(len(u))
    u0, u1 = u[rows, k], u[rows, k + 1]
    fraction = np.clip((u_bottle - u0) / np.where(u1 > u0, u1 - u0, 1.0), 0.0, 1.0)
    v_at = v[rows, k] + fraction * (v[rows, k + 1] - v[rows, k])
    return np.where(reached, np.sign(v_at), 0.0)


def _segment_distance(paths: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Smallest distance ``(n,)`` from ``point`` to each polyline ``(n, T, 2)``, segment by segment."""
    a, b = paths[:, :-1], paths[:, 1:]
    ab = b - a
    denom = np.maximum(np.einsum("ntk,ntk->nt", ab, ab), 1e-18)
    t = np.clip(np.einsum("ntk,ntk->nt", point - a, ab) / denom, 0.0, 1.0)
    offset = a + t[..., None] * ab - point
    return np.sqrt(np.min(np.einsum("ntk,ntk->nt", offset, offset), axis=1))
