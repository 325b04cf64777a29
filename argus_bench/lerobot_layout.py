"""A benchmark env in the observation layout of LeRobot's rollout (``lerobot-eval``).

LeRobot's rollout keeps ``pixels`` and ``agent_pos`` and passes other array keys through as
``observation.<key>``; :class:`LeRobotLayout` therefore hands out ``depth.<cam>`` (->
``observation.depth.<cam>``, in ``depth_unit``) and the calibration of the episode's cameras as
``camera.<cam>.K`` / ``camera.<cam>.T_world_cam`` (-> ``observation.camera.<cam>.*``, which the ARGUS
view reads like a dataset's ``camera.*`` columns).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from argus.schema import DEPTH_SCALE_TO_M, calibration_keys, cameras_in, check_depth_unit, depth_key, image_key

NEW_ROLLOUT_OPTION = "lerobot_new_rollout"  # lerobot.envs.utils: marks rollout()'s own resets


class LeRobotLayout(gym.Wrapper):
    """A benchmark env (e.g. :class:`~argus_bench.tabletop.env.TabletopEnv`) with observations in the layout LeRobot's rollout expects."""

    def __init__(self, env, depth_unit: str = "mm") -> None:
        super().__init__(env)
        self.depth_scale = 1.0 / DEPTH_SCALE_TO_M[check_depth_unit(depth_unit)]  # metres -> the policy's unit
        self._max_episode_steps = env.max_episode_steps
        src = env.observation_space.spaces
        cams = cameras_in(src)
        spaces: dict[str, gym.Space] = {"pixels": gym.spaces.Dict({c: src[image_key(c)] for c in cams}),
                                        "agent_pos": src["observation.state"]}
        for c in cams:
            if depth_key(c) in src:
                spaces[f"depth.{c}"] = gym.spaces.Box(0.0, np.inf, src[depth_key(c)].shape, np.float32)
            for k in calibration_keys(c):
                spaces[k] = src[k]
        self.observation_space = gym.spaces.Dict(spaces)
        self.cameras = cams

    @property
    def task_description(self) -> str:
        return self.env.unwrapped.instruction

    @property
    def task(self) -> str:
        """The instruction, as LeRobot's ``get_attr("task")`` reads it across processes: a string, not the simulator's
        task object (which holds MuJoCo state that cannot be pickled, and killed async eval workers)."""
        return self.task_description

    def _convert(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        out: dict[str, Any] = {"pixels": {c: obs[image_key(c)] for c in self.cameras},
                               "agent_pos": obs["observation.state"]}
        for c in self.cameras:
            if depth_key(c) in obs:
                out[f"depth.{c}"] = (obs[depth_key(c)] * self.depth_scale).astype(np.float32)
            for k in calibration_keys(c):
                out[k] = obs[k]
        return out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        opts = {k: v for k, v in (options or {}).items() if k != NEW_ROLLOUT_OPTION}
        obs, info = self.env.reset(seed=seed, options=opts or None)
        return self._convert(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._convert(obs), reward, terminated, truncated, info


