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

``reset(seed=s, options={"cameras": ..., "object_seed": ..., "camera_seed": ...})`` as every benchmark's
(:class:`argus_bench.env.BenchmarkEnv`): ``cameras`` is ``"fixed"``, ``"diverse"``, a region
``"a"``-``"e"`` or two :class:`~argus_bench.cameras.CameraPose`; the layout is Meta-World's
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
from argus_bench.env import CAMERA_NAMES, BenchmarkEnv  # noqa: F401  (CAMERA_NAMES: this module's API)
from argus_bench.metaworld.cameras import DEFAULT_FOVY, CameraPose, fit_distance, resolve_cameras
from argus_bench.metaworld.tasks import MAX_EPISODE_STEPS, TASKS, MetaWorldTask, box_centre, box_radius, make_raw_env

METAWORLD_HZ = 80
"""Meta-World's step rate (5 physics steps of 2.5 ms)."""
SUBSTEPS = 2
"""Meta-World steps per action."""
CONTROL_HZ = METAWORLD_HZ // SUBSTEPS
STATE_NAMES = ["hand_x", "hand_y", "hand_z", "gripper_opening"]
ACTION_NAMES = ["hand_target_x", "hand_target_y", "hand_target_z", "grab_effort"]
CAMERA_SLOTS = ("corner", "corner2")
"""Meta-World's world cameras that the env re-poses as cam0 / cam1 (their original poses are not used)."""
VISUAL = {"shadows": False, "offsamples": 0}
"""Render settings applied to the model (recorded with every dataset)."""


class MetaWorldEnv(BenchmarkEnv):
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
        super().__init__(task, TASKS, max_episode_steps, MAX_EPISODE_STEPS, image_size, cameras, obs_mode, fovy,
                         render_mode)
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
        self._cam_ids = [self.model.camera(n).id for n in CAMERA_SLOTS]
        self._mocap = int(self.model.body_mocapid[self.model.body("mocap").id])
        self._raw_obs = np.zeros(39)
        self._success = False
        self.observation_space = self._observation_space(len(STATE_NAMES))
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
        """The hand's measured position ``[3]`` (Meta-World's state), world m."""
        return np.asarray(self._raw_obs[:3], float).copy()

    def state(self) -> np.ndarray:
        """``observation.state`` ``[4]`` float32: hand x, y, z (world m) and the gripper's opening."""
        return np.asarray(self._raw_obs[:4], np.float32).copy()

    # -- the benchmark's parts of BenchmarkEnv ------------------------------------------------
    def _resolve_cameras(self, cameras: Any, rng: np.random.Generator) -> list[CameraPose]:
        return resolve_cameras(cameras, rng, self.look_at, self.view_unit, self.fovy)

    def _is_success(self) -> bool:
        return self._success

    def _reset_scene(self, object_seed: int) -> None:
        mw = self.metaworld_env
        mw.seed(int(object_seed))
        raw, _ = mw.reset()
        self._raw_obs = np.asarray(raw, float)
        self._success = bool(mw.evaluate_state(raw, np.zeros(4, np.float32))[1]["success"])

    # -- gym API -----------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One control step: ``action [4]`` = hand target x, y, z (world m, absolute) and grab effort in [-1, 1],
        reached through :data:`SUBSTEPS` Meta-World steps. Returns gymnasium's (observation, reward = success,
        terminated = success, truncated, info)."""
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

    def close(self) -> None:
        super().close()
        self.metaworld_env.close()
