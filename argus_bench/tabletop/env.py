"""Gymnasium environments of the viewpoint benchmark (one per task).

Observation (dict, keys as in the LeRobot datasets written by :mod:`argus_bench.generate`):

- ``observation.images.cam{0,1}``: uint8 ``[H, W, 3]`` RGB
- ``observation.depth.cam{0,1}``: float32 ``[H, W]`` z-depth in metres (0 = no measurement)
- ``observation.state``: float32 ``[5]`` = ee x, y, z (world, m), ee yaw (rad), gripper opening (m)
- ``camera.cam{0,1}.T_world_cam``: float32 ``[16]`` row-major OpenCV camera-to-world
- ``camera.cam{0,1}.K``: float32 ``[9]`` row-major intrinsics for the returned image size

Action: float32 ``[5]`` = ee target x, y, z (world = robot base frame, m), ee target yaw (rad),
gripper command (0 = open, 1 = closed), at ``CONTROL_HZ``. The mocap target moves linearly to the
commanded pose over the control period (at most ``MAX_STEP`` m and ``MAX_YAW_STEP`` rad per step).

``reset(seed=s, options={"cameras": ...})`` (:class:`argus_bench.env.BenchmarkEnv`, shared with Meta-World):
``cameras`` is ``"fixed"``, ``"diverse"``, a region ``"a"``-``"e"`` or two
:class:`~argus_bench.tabletop.cameras.CameraPose`; ``object_seed`` / ``camera_seed`` override the two random
streams derived from ``seed``. Episodes are deterministic given these.
``info["is_success"]`` is the task's geometric success check; success terminates the episode.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from argus_bench import _gl  # noqa: F401
from argus_bench.env import BenchmarkEnv
from argus_bench.tabletop.cameras import DEFAULT_FOVY, CameraPose, resolve_cameras
from argus_bench.tabletop.scene import CAMERA_NAMES, FINGER_MAX, build_xml
from argus_bench.tabletop.tasks import TASK_CLASSES, TASKS, Task, quat_yaw, yaw_quat

import mujoco  # noqa: E402

CONTROL_HZ = 10
SUBSTEPS_PER_CHUNK = 5
MAX_STEP = 0.08
MAX_YAW_STEP = 0.5
WORKSPACE_LOW = np.array([0.05, -0.45, 0.0, -np.pi, 0.0], np.float32)
WORKSPACE_HIGH = np.array([0.95, 0.45, 0.35, np.pi, 1.0], np.float32)
STATE_NAMES = ["ee_x", "ee_y", "ee_z", "ee_yaw", "gripper_opening"]
ACTION_NAMES = ["ee_target_x", "ee_target_y", "ee_target_z", "ee_target_yaw", "gripper_close"]
MAX_EPISODE_STEPS = {"pick_place": 80, "stack": 80}


class TabletopEnv(BenchmarkEnv):
    """Tabletop manipulation with a mocap parallel gripper and two re-posable RGB-D cameras."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "pick_place",
        image_size: int | tuple[int, int] = 128,
        cameras: Any = "fixed",
        obs_mode: str = "rgbd",
        max_episode_steps: int | None = None,
        fovy: float = DEFAULT_FOVY,
        render_mode: str | None = None,
    ):
        super().__init__(task, TASKS, max_episode_steps, MAX_EPISODE_STEPS, image_size, cameras, obs_mode, fovy,
                         render_mode)
        self.model = mujoco.MjModel.from_xml_string(build_xml(task, (self.height, self.width), self.fovy))
        self.data = mujoco.MjData(self.model)
        self.dt = 1.0 / CONTROL_HZ
        self.n_substeps = int(round(self.dt / self.model.opt.timestep))
        self.task: Task = TASK_CLASSES[task](self)
        self.instruction = self.task.instruction
        m = self.model
        self._mocap = m.body_mocapid[m.body("gripper_target").id]
        self._gripper_body = m.body("gripper").id
        self._gripper_qadr = m.jnt_qposadr[m.joint("gripper_free").id]
        self._gripper_vadr = m.jnt_dofadr[m.joint("gripper_free").id]
        self._finger_q = [m.jnt_qposadr[m.joint(n).id] for n in ("finger_l", "finger_r")]
        self._finger_geoms = {m.geom("finger_l").id, m.geom("finger_r").id, m.geom("palm").id}
        self._cam_ids = [m.camera(n).id for n in CAMERA_NAMES]
        self.observation_space = self._observation_space(len(STATE_NAMES))
        self.action_space = gym.spaces.Box(WORKSPACE_LOW, WORKSPACE_HIGH, dtype=np.float32)

    # -- simulator state ---------------------------------------------------------------------
    def body_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self.model.body(name).id].copy()

    def body_speed(self, name: str) -> float:
        m = self.model
        b = m.body(name).id
        if m.body_jntnum[b] == 0:
            return 0.0
        adr = m.jnt_dofadr[m.body_jntadr[b]]
        return float(np.linalg.norm(self.data.qvel[adr : adr + 3]))

    def ee_pos(self) -> np.ndarray:
        return self.data.xpos[self._gripper_body].copy()

    def ee_yaw(self) -> float:
        return quat_yaw(self.data.xquat[self._gripper_body])

    def gripper_opening(self) -> float:
        return float(self.data.qpos[self._finger_q[0]] + self.data.qpos[self._finger_q[1]])

    def gripper_touches(self, body: str) -> bool:
        """Whether a finger or the palm touches any geom of ``body``."""
        n = self.data.ncon
        if n == 0:
            return False
        geoms = self.data.contact.geom[:n]
        bid = self.model.body(body).id
        gb = self.model.geom_bodyid[geoms]
        fing = np.isin(geoms, list(self._finger_geoms))
        return bool(((fing[:, 0] & (gb[:, 1] == bid)) | (fing[:, 1] & (gb[:, 0] == bid))).any())

    def state(self) -> np.ndarray:
        return np.array([*self.ee_pos(), self.ee_yaw(), self.gripper_opening()], np.float32)

    # -- the benchmark's parts of BenchmarkEnv ------------------------------------------------
    def _cameras_moved(self) -> None:
        mujoco.mj_kinematics(self.model, self.data)  # the frames after a re-pose show the current qpos
        super()._cameras_moved()

    def _resolve_cameras(self, cameras: Any, rng: np.random.Generator) -> list[CameraPose]:
        return resolve_cameras(cameras, rng, self.fovy)

    def _is_success(self) -> bool:
        return self.task.is_success()

    def _reset_scene(self, object_seed: int) -> None:
        obj_rng = np.random.default_rng(object_seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        home = np.array([obj_rng.uniform(0.42, 0.58), obj_rng.uniform(-0.1, 0.1), obj_rng.uniform(0.2, 0.26)])
        d.qpos[self._gripper_qadr : self._gripper_qadr + 3] = home
        d.qpos[self._gripper_qadr + 3 : self._gripper_qadr + 7] = yaw_quat(0.0)
        d.mocap_pos[self._mocap] = home
        d.mocap_quat[self._mocap] = yaw_quat(0.0)
        for q in self._finger_q:
            d.qpos[q] = FINGER_MAX
        d.ctrl[0] = FINGER_MAX
        self.task.reset(obj_rng)
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=50)  # let objects settle on the table (0.1 s)
        self._target = np.array([*home, 0.0])

    # -- gym API -----------------------------------------------------------------------------
    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (5,) or not np.isfinite(a).all():
            raise ValueError(f"action must be 5 finite numbers [x, y, z, yaw, grip]; got shape {np.shape(action)}")
        a = np.clip(a, WORKSPACE_LOW, WORKSPACE_HIGH)
        start = self._target.copy()
        goal = a[:4].copy()
        delta = goal[:3] - start[:3]
        dist = np.linalg.norm(delta)
        if dist > MAX_STEP:
            goal[:3] = start[:3] + delta * (MAX_STEP / dist)
        dyaw = (goal[3] - start[3] + np.pi) % (2 * np.pi) - np.pi
        goal[3] = start[3] + np.clip(dyaw, -MAX_YAW_STEP, MAX_YAW_STEP)
        self.data.ctrl[0] = FINGER_MAX * (1.0 - a[4])
        m, d = self.model, self.data
        n_chunks = max(self.n_substeps // SUBSTEPS_PER_CHUNK, 1)
        for k in range(1, n_chunks + 1):
            p = start + (goal - start) * (k / n_chunks)
            d.mocap_pos[self._mocap] = p[:3]
            d.mocap_quat[self._mocap] = yaw_quat(p[3])
            mujoco.mj_step(m, d, nstep=SUBSTEPS_PER_CHUNK)
        self._target = goal
        self._steps += 1
        info = self._info()
        success = info["is_success"]
        truncated = self._steps >= self.max_episode_steps and not success
        return self._obs(), float(success), bool(success), bool(truncated), info
