"""Gymnasium env of a Meta-World v3 task with two calibrated RGB-D cameras placed per episode.

Observation (dict, keys as in the datasets written by ``python -m argus_bench.generate benchmark=metaworld``;
:mod:`argus.schema`):

- ``observation.images.cam{0,1}``: uint8 ``[H, W, 3]`` RGB
- ``observation.depth.cam{0,1}``: float32 ``[H, W]`` z-depth in metres (0 = no measurement)
- ``observation.state``: float32 ``[4]`` = hand x, y, z (world, m), gripper opening (Meta-World's, 0 closed .. 1 open)
- ``camera.cam{0,1}.T_world_cam``: float32 ``[16]`` row-major OpenCV camera-to-world
- ``camera.cam{0,1}.K``: float32 ``[9]`` row-major intrinsics for the returned image size

World = Meta-World's world frame, which is the Sawyer's base frame (metres, z up; the table top is z = 0
and the table lies along +y in front of the robot).

Action: float32 ``[4]`` = absolute hand target x, y, z (world, m) and the grab effort (Meta-World's: -1
open .. 1 close), at ``CONTROL_HZ`` = 40 Hz. One action is ``SUBSTEPS`` = 2 Meta-World steps (80 Hz) whose
mocap displacement moves linearly to the target, at most Meta-World's own 1 cm per axis per step. Why
this form and rate: absolute end-effector targets, as the tabletop stores, so that both benchmarks share
the policies' action handling (absolute, or relative to the state's xyz); 40 Hz gives the experts 25-60
decisions per demonstration (pick-place 27), as the tabletop's 30-40 at its 10 Hz, so the one CPU recipe
(horizon 16, 8 actions executed per chunk) replans several times per episode. At 10 Hz (8 Meta-World
steps per action) pick-place would take 7 actions, less than one executed chunk. With ``SUBSTEPS = 1`` the
action and the expert are Meta-World's own, exactly.

``reset(seed=s, options={"cameras": ..., "object_seed": ..., "camera_seed": ...})`` as
:meth:`argus_bench.tabletop.env.TabletopEnv.reset`: ``cameras`` is ``"fixed"``, ``"diverse"``, a region
``"a"``-``"e"`` or two :class:`~argus_bench.tabletop.cameras.CameraPose`; the layout is Meta-World's
seeded layout ``object_seed``. ``info["is_success"]`` is Meta-World's success check; success terminates.

Rendering (:data:`VISUAL`): shadows off and no multisampling. Measured on 2 shared CPU cores (Mesa
llvmpipe, 128 px): 130 ms per RGB-D frame with Meta-World's defaults (4096 shadow map, 4x multisampling),
45 ms with a 1024 map and no multisampling, 20-30 ms without shadows. Multisampling off also makes every
depth pixel the depth of the surface at the pixel's centre (:class:`argus_bench.render.RGBDRenderer`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from argus_bench import _gl  # noqa: F401  (must run before mujoco / metaworld are imported)
from argus_bench.metaworld.cameras import DEFAULT_FOVY, fit_distance, resolve_cameras
from argus_bench.metaworld.tasks import MAX_EPISODE_STEPS, TASKS, MetaWorldTask, box_centre, box_radius, make_raw_env
from argus_bench.render import RGBDRenderer
from argus_bench.tabletop.cameras import CameraPose, mujoco_cam_quat

import mujoco  # noqa: E402

METAWORLD_HZ = 80
"""Meta-World's step rate (5 physics steps of 2.5 ms)."""
SUBSTEPS = 2
"""Meta-World steps per action."""
CONTROL_HZ = METAWORLD_HZ // SUBSTEPS
STATE_NAMES = ["hand_x", "hand_y", "hand_z", "gripper_opening"]
ACTION_NAMES = ["hand_target_x", "hand_target_y", "hand_target_z", "grab_effort"]
CAMERA_NAMES = ("cam0", "cam1")
CAMERA_SLOTS = ("corner", "corner2")
"""Meta-World's world cameras that the env re-poses as cam0 / cam1 (their original poses are not used)."""
VISUAL = {"shadows": False, "offsamples": 0}
"""Render settings applied to the model (recorded with every dataset)."""
OBS_MODES = ("rgbd", "rgb", "state")


def _image_hw(image_size: int | tuple[int, int] | list[int]) -> tuple[int, int]:
    if isinstance(image_size, (int, np.integer)):
        return int(image_size), int(image_size)
    if isinstance(image_size, (tuple, list)) and len(image_size) == 2:
        return int(image_size[0]), int(image_size[1])
    raise ValueError(f"image_size must be an int or (height, width); got {image_size!r}")


class MetaWorldEnv(gym.Env):
    """A Meta-World v3 task (MT1, seeded layouts) with two re-posable calibrated RGB-D cameras."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "pick-place-v3",
        image_size: int | tuple[int, int] = 128,
        cameras: Any = "fixed",
        obs_mode: str = "rgbd",
        max_episode_steps: int | None = None,
        fovy: float = DEFAULT_FOVY,
        render_mode: str | None = None,
    ):
        if task not in TASKS:
            raise ValueError(f"task must be one of {list(TASKS)}; got {task!r}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {list(OBS_MODES)}; got {obs_mode!r}")
        self.task_name = task
        self.height, self.width = _image_hw(image_size)
        self.obs_mode = obs_mode
        self.default_cameras = cameras
        self.fovy = float(fovy)
        self.render_mode = render_mode
        self.max_episode_steps = int(max_episode_steps or MAX_EPISODE_STEPS[task])
        self.substeps = SUBSTEPS
        self.metaworld_env = make_raw_env(task)
        self.model, self.data = self.metaworld_env.model, self.metaworld_env.data
        self.action_scale = float(self.metaworld_env.action_scale)
        self.model.vis.quality.offsamples = VISUAL["offsamples"]
        if not VISUAL["shadows"]:
            self.model.light_castshadow[:] = 0
        self.look_at = box_centre(task)
        self.view_unit = fit_distance(box_radius(task), self.fovy)  # camera distances are multiples of it
        self.task = MetaWorldTask(self)
        self.instruction = self.task.instruction
        self._renderer: RGBDRenderer | None = None
        self._cam_ids = [self.model.camera(n).id for n in CAMERA_SLOTS]
        self._mocap = int(self.model.body_mocapid[self.model.body("mocap").id])
        self.camera_poses: list[CameraPose] = []
        self._calib: dict[str, np.ndarray] = {}
        self._raw_obs = np.zeros(39)
        self._success = False
        self._steps = 0

        h, w = self.height, self.width
        spaces: dict[str, gym.Space] = {}
        if obs_mode != "state":
            for n in CAMERA_NAMES:
                spaces[f"observation.images.{n}"] = gym.spaces.Box(0, 255, (h, w, 3), np.uint8)
                if obs_mode == "rgbd":
                    spaces[f"observation.depth.{n}"] = gym.spaces.Box(0.0, np.inf, (h, w), np.float32)
        spaces["observation.state"] = gym.spaces.Box(-np.inf, np.inf, (len(STATE_NAMES),), np.float32)
        for n in CAMERA_NAMES:
            spaces[f"camera.{n}.T_world_cam"] = gym.spaces.Box(-np.inf, np.inf, (16,), np.float32)
            spaces[f"camera.{n}.K"] = gym.spaces.Box(-np.inf, np.inf, (9,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        mw = self.metaworld_env
        self.action_space = gym.spaces.Box(np.array([*mw.mocap_low, -1.0], np.float32),
                                           np.array([*mw.mocap_high, 1.0], np.float32), dtype=np.float32)

    # -- simulator state ---------------------------------------------------------------------
    def metaworld_state(self) -> np.ndarray:
        """Meta-World's own 39-D state vector of the current step (what its scripted experts read)."""
        return self._raw_obs.copy()

    def mocap_pos(self) -> np.ndarray:
        """The hand's commanded position (the mocap body the hand is welded to), world m."""
        return self.data.mocap_pos[self._mocap].copy()

    def hand_pos(self) -> np.ndarray:
        return np.asarray(self._raw_obs[:3], float).copy()

    def state(self) -> np.ndarray:
        return np.asarray(self._raw_obs[:4], np.float32).copy()

    # -- cameras -----------------------------------------------------------------------------
    def set_cameras(self, poses: list[CameraPose]) -> None:
        """Place cam0 / cam1 at ``poses`` (the model's cameras move; K and T_world_cam are recorded)."""
        if len(poses) != len(CAMERA_NAMES):
            raise ValueError(f"cameras must be {len(CAMERA_NAMES)} poses; got {len(poses)}")
        calib = {}
        for n, cid, p in zip(CAMERA_NAMES, self._cam_ids, poses):
            T = p.T_world_cam()
            self.model.cam_pos[cid] = T[:3, 3]
            self.model.cam_quat[cid] = mujoco_cam_quat(T)
            self.model.cam_fovy[cid] = p.fovy
            calib[f"camera.{n}.T_world_cam"] = T.astype(np.float32).reshape(16)
            calib[f"camera.{n}.K"] = p.K(self.height, self.width).astype(np.float32).reshape(9)
        self.camera_poses = list(poses)
        self._calib = calib
        mujoco.mj_camlight(self.model, self.data)

    def calibration(self) -> dict[str, np.ndarray]:
        """Per-camera ``T_world_cam`` (16,) and ``K`` (9,), float32 row-major, keyed as in the datasets."""
        return {k: v.copy() for k, v in self._calib.items()}

    @property
    def renderer(self) -> RGBDRenderer:
        if self._renderer is None:
            self._renderer = RGBDRenderer(self.model, self.height, self.width)
        return self._renderer

    def render_camera(self, camera: str | int, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB ``[H, W, 3]`` uint8 and depth ``[H, W]`` float32 m of ``cam0`` / ``cam1`` (or any model camera id)."""
        if isinstance(camera, str) and camera in CAMERA_NAMES:
            camera = self._cam_ids[CAMERA_NAMES.index(camera)]
        return self.renderer.render(self.data, camera, depth)

    def observe(self) -> dict[str, np.ndarray]:
        """The current state's observation from the current cameras (after :meth:`set_cameras`)."""
        return self._obs()

    # -- gym API -----------------------------------------------------------------------------
    def _obs(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        if self.obs_mode != "state":
            for n in CAMERA_NAMES:
                rgb, depth = self.render_camera(n, depth=self.obs_mode == "rgbd")
                obs[f"observation.images.{n}"] = rgb
                if depth is not None:
                    obs[f"observation.depth.{n}"] = depth
        obs["observation.state"] = self.state()
        obs.update(self.calibration())
        return obs

    def _info(self) -> dict[str, Any]:
        return {"is_success": self._success, "task": self.instruction, "camera_poses": list(self.camera_poses),
                "objects": self.task.privileged()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"cameras", "object_seed", "camera_seed"}
        if unknown:
            raise ValueError(f"options must only have keys cameras, object_seed, camera_seed; got {sorted(unknown)}")
        s_obj, s_cam = (int(v) for v in self.np_random.integers(0, 2**31 - 1, size=2))
        obj_seed = int(options.get("object_seed", s_obj))
        cam_rng = np.random.default_rng(options.get("camera_seed", s_cam))
        mw = self.metaworld_env
        mw.seed(obj_seed)
        raw, _ = mw.reset()
        self._raw_obs = np.asarray(raw, float)
        self._success = bool(mw.evaluate_state(raw, np.zeros(4, np.float32))[1]["success"])
        self._steps = 0
        self.set_cameras(resolve_cameras(options.get("cameras", self.default_cameras), cam_rng, self.look_at, self.view_unit,
                                         self.fovy))
        return self._obs(), self._info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,) or not np.isfinite(a).all():
            raise ValueError(f"action must be 4 finite numbers [x, y, z, grab_effort]; got {np.shape(action)} {action!r}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        # Meta-World's action per step: the mocap displacement / action_scale, in [-1, 1] per axis
        per_step = np.clip((a[:3] - self.mocap_pos()) / (self.action_scale * self.substeps), -1.0, 1.0)
        mw_action = np.array([*per_step, a[3]], np.float32)
        mw, info = self.metaworld_env, {}
        for _ in range(self.substeps):
            raw, _, _, _, info = mw.step(mw_action)
        self._raw_obs = np.asarray(raw, float)
        self._success = bool(info.get("success", False))
        self._steps += 1
        unstable = bool(mw._did_see_sim_exception)  # Meta-World froze the state: end the episode
        truncated = (self._steps >= self.max_episode_steps or unstable) and not self._success
        out = self._info()
        out["metaworld_reward"] = float(info.get("unscaled_reward", 0.0))
        return self._obs(), float(self._success), self._success, bool(truncated), out

    def expert(self):
        """Meta-World's scripted expert for the current episode (call right after ``reset``)."""
        return self.task.expert()

    def render(self):
        if self.render_mode == "rgb_array":
            return self.render_camera(CAMERA_NAMES[0], depth=False)[0]
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.metaworld_env.close()
