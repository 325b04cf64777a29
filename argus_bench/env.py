"""What the benchmarks' gymnasium envs share: two re-posable calibrated RGB-D cameras and the observation in
the datasets' schema (:mod:`argus.schema`).

Observation (dict): ``observation.images.cam{0,1}`` uint8 ``[H, W, 3]``, ``observation.depth.cam{0,1}``
float32 ``[H, W]`` z-depth in metres (0 = no measurement; ``obs_mode="rgbd"`` only), ``observation.state``
float32 ``[S]`` (the benchmark's), ``camera.cam{0,1}.T_world_cam`` float32 ``[16]`` (row-major OpenCV
camera-to-world) and ``camera.cam{0,1}.K`` float32 ``[9]`` (row-major, for the returned image size).

``reset(seed=s, options={"cameras": ..., "object_seed": ..., "camera_seed": ...})``: ``cameras`` is a regime
or region name of the benchmark or two :class:`~argus_bench.cameras.CameraPose`; ``object_seed`` /
``camera_seed`` override the two random streams derived from ``seed``. A benchmark's env subclasses
:class:`BenchmarkEnv` with its scene (:meth:`~BenchmarkEnv._reset_scene`), its cameras
(:meth:`~BenchmarkEnv._resolve_cameras`), its state, success check and ``step``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from argus.schema import K_key, STATE, T_key, depth_key, image_key
from argus_bench import _gl  # noqa: F401  (must run before mujoco is imported)
from argus_bench.cameras import CAMERA_NAMES, MIN_IMAGE_PX, CameraPose, mujoco_cam_quat
from argus_bench.render import RGBDRenderer

import mujoco  # noqa: E402

"""The benchmarks' two cameras, as named in the observations and datasets."""
OBS_MODES = ("rgbd", "rgb", "state")
RESET_OPTIONS = ("cameras", "object_seed", "camera_seed")


def image_hw(image_size: int | tuple[int, int] | list[int]) -> tuple[int, int]:
    """``(height, width)`` from an int (square) or a pair, each at least :data:`MIN_IMAGE_PX`."""
    def is_int(v: Any) -> bool:
        return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))

    if is_int(image_size):
        hw = (int(image_size), int(image_size))
    elif isinstance(image_size, (tuple, list)) and len(image_size) == 2 and all(is_int(v) for v in image_size):
        hw = (int(image_size[0]), int(image_size[1]))
    else:
        hw = None
    if hw is None or min(hw) < MIN_IMAGE_PX:
        raise ValueError(f"image_size must be an int >= {MIN_IMAGE_PX} or (height, width) of ints >= {MIN_IMAGE_PX}; "
                         f"got {image_size!r}")
    return hw


class BenchmarkEnv(gym.Env):
    """Base of the benchmarks' envs: the cameras, their calibration, the observation and the reset options.

    A subclass sets ``model`` / ``data`` (MuJoCo), ``_cam_ids`` (the model's camera ids that are cam0 / cam1)
    and ``task`` (with ``expert()`` and ``privileged()``), builds its spaces with :meth:`_observation_space`
    and implements :meth:`state`, :meth:`_is_success`, :meth:`_reset_scene`, :meth:`_resolve_cameras`
    and ``step``.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    _cam_ids: list[int]

    def __init__(self, task: str, tasks: Sequence[str], max_episode_steps: int | None,
                 default_max_steps: Mapping[str, int], image_size: int | tuple[int, int], cameras: Any, obs_mode: str,
                 fovy: float, render_mode: str | None):
        if task not in tasks:
            raise ValueError(f"task must be one of {list(tasks)}; got {task!r}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {list(OBS_MODES)}; got {obs_mode!r}")
        if not 1.0 <= float(fovy) <= 170.0:
            raise ValueError(f"fovy must be a vertical field of view in [1, 170] degrees; got {fovy!r}")
        if max_episode_steps is not None and not (isinstance(max_episode_steps, (int, np.integer))
                                                  and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps must be an int >= 1 or None (the task's); got {max_episode_steps!r}")
        self.task_name = task
        self.height, self.width = image_hw(image_size)
        self.obs_mode = obs_mode
        self.default_cameras = cameras
        self.fovy = float(fovy)
        self.render_mode = render_mode
        self.max_episode_steps = int(default_max_steps[task] if max_episode_steps is None else max_episode_steps)
        self._renderer: RGBDRenderer | None = None
        self.camera_poses: list[CameraPose] = []
        self._calib: dict[str, np.ndarray] = {}
        self._steps = 0

    def _observation_space(self, state_dim: int) -> gym.spaces.Dict:
        """The observation's space for this ``obs_mode`` and image size (state ``[state_dim]``)."""
        h, w = self.height, self.width
        spaces: dict[str, gym.Space] = {}
        if self.obs_mode != "state":
            for n in CAMERA_NAMES:
                spaces[image_key(n)] = gym.spaces.Box(0, 255, (h, w, 3), np.uint8)
                if self.obs_mode == "rgbd":
                    spaces[depth_key(n)] = gym.spaces.Box(0.0, np.inf, (h, w), np.float32)
        spaces[STATE] = gym.spaces.Box(-np.inf, np.inf, (state_dim,), np.float32)
        for n in CAMERA_NAMES:
            spaces[T_key(n)] = gym.spaces.Box(-np.inf, np.inf, (16,), np.float32)
            spaces[K_key(n)] = gym.spaces.Box(-np.inf, np.inf, (9,), np.float32)
        return gym.spaces.Dict(spaces)

    # -- what a benchmark brings -------------------------------------------------------------
    def state(self) -> np.ndarray:
        """``observation.state`` float32 ``[S]``."""
        raise NotImplementedError

    def _is_success(self) -> bool:
        raise NotImplementedError

    def _reset_scene(self, object_seed: int) -> None:
        """Reset the simulation to the layout of ``object_seed`` (the cameras are placed after it)."""
        raise NotImplementedError

    def _resolve_cameras(self, cameras: Any, rng: np.random.Generator) -> list[CameraPose]:
        """The camera pair of a spec (regime / region name, or two poses), drawn from ``rng``."""
        raise NotImplementedError

    def _cameras_moved(self) -> None:
        """Refresh what MuJoCo derives from the camera poses (after :meth:`set_cameras` moved them)."""
        mujoco.mj_camlight(self.model, self.data)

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
            calib[T_key(n)] = T.astype(np.float32).reshape(16)
            calib[K_key(n)] = p.K(self.height, self.width).astype(np.float32).reshape(9)
        self.camera_poses = list(poses)
        self._calib = calib
        self._cameras_moved()

    def calibration(self) -> dict[str, np.ndarray]:
        """Per-camera ``T_world_cam`` (16,) and ``K`` (9,), float32 row-major, keyed as in the datasets."""
        return {k: v.copy() for k, v in self._calib.items()}

    @property
    def renderer(self) -> RGBDRenderer:
        if self._renderer is None:
            self._renderer = RGBDRenderer(self.model, self.height, self.width)
        return self._renderer

    def render_camera(self, camera: str | int, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB ``[H, W, 3]`` uint8 and depth ``[H, W]`` float32 m of ``cam0`` / ``cam1`` (or any model camera)."""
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
                obs[image_key(n)] = rgb
                if depth is not None:
                    obs[depth_key(n)] = depth
        obs[STATE] = self.state()
        obs.update(self.calibration())
        return obs

    def _info(self) -> dict[str, Any]:
        return {
            "is_success": self._is_success(),
            "task": self.instruction,
            "camera_poses": list(self.camera_poses),
            "objects": self.task.privileged(),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"options must only have keys {', '.join(RESET_OPTIONS)}; got {sorted(unknown)}")
        s_obj, s_cam = (int(v) for v in self.np_random.integers(0, 2**31 - 1, size=2))
        self._reset_scene(options.get("object_seed", s_obj))
        self._steps = 0
        cam_rng = np.random.default_rng(options.get("camera_seed", s_cam))
        self.set_cameras(self._resolve_cameras(options.get("cameras", self.default_cameras), cam_rng))
        return self._obs(), self._info()

    def expert(self):
        """The task's scripted expert for the current episode (call right after ``reset``)."""
        return self.task.expert()

    def render(self):
        if self.render_mode == "rgb_array":
            return self.render_camera(CAMERA_NAMES[0], depth=False)[0]
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
