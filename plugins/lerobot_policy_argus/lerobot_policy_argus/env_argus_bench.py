"""The ArgusBench tasks as a LeRobot environment: ``lerobot-eval --env.type=argus_bench``.

    lerobot-eval --policy.path=<pretrained_model> --env.type=argus_bench --env.task=pick_place --env.cameras=c \
        --eval.n_episodes=10 --eval.batch_size=5

``cameras``: a region ``a``-``e`` (each episode draws a new camera pair in it, as the study does), ``fixed``
(region (a)'s two training cameras) or ``diverse``. LeRobot's rollout keeps ``pixels`` and ``agent_pos``
and passes other array keys through as ``observation.<key>``; the wrapper below therefore hands out
``depth.<cam>`` (-> ``observation.depth.<cam>``, in ``depth_unit``) and the calibration of the episode's
cameras as ``camera.<cam>.K`` / ``camera.<cam>.T_world_cam`` (-> ``observation.camera.<cam>.*``, which the
ARGUS view reads like a dataset's ``camera.*`` columns). Seeds come from ``lerobot-eval``'s ``--seed``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

CAMERA_CHOICES = ("a", "b", "c", "d", "e", "fixed", "diverse")
NEW_ROLLOUT_OPTION = "lerobot_new_rollout"  # lerobot.envs.utils: marks rollout()'s own resets


class LeRobotBenchEnv(gym.Wrapper):
    """A :class:`argus.bench.env.TabletopEnv` with observations in the layout LeRobot's rollout expects."""

    def __init__(self, env, depth_unit: str = "mm") -> None:
        super().__init__(env)
        if depth_unit not in ("m", "mm"):
            raise ValueError(f"depth_unit must be 'm' or 'mm'; got {depth_unit!r}")
        self.depth_scale = 1000.0 if depth_unit == "mm" else 1.0
        self._max_episode_steps = env.max_episode_steps
        src = env.observation_space.spaces
        cams = [k.split(".", 2)[2] for k in src if k.startswith("observation.images.")]
        spaces: dict[str, gym.Space] = {"pixels": gym.spaces.Dict({c: src[f"observation.images.{c}"] for c in cams}),
                                        "agent_pos": src["observation.state"]}
        for c in cams:
            if f"observation.depth.{c}" in src:
                spaces[f"depth.{c}"] = gym.spaces.Box(0.0, np.inf, src[f"observation.depth.{c}"].shape, np.float32)
            spaces[f"camera.{c}.K"] = src[f"camera.{c}.K"]
            spaces[f"camera.{c}.T_world_cam"] = src[f"camera.{c}.T_world_cam"]
        self.observation_space = gym.spaces.Dict(spaces)
        self.cameras = cams

    @property
    def task_description(self) -> str:
        return self.env.unwrapped.instruction

    def _convert(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        out: dict[str, Any] = {"pixels": {c: obs[f"observation.images.{c}"] for c in self.cameras},
                               "agent_pos": obs["observation.state"]}
        for c in self.cameras:
            if f"observation.depth.{c}" in obs:
                out[f"depth.{c}"] = (obs[f"observation.depth.{c}"] * self.depth_scale).astype(np.float32)
            out[f"camera.{c}.K"] = obs[f"camera.{c}.K"]
            out[f"camera.{c}.T_world_cam"] = obs[f"camera.{c}.T_world_cam"]
        return out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        opts = {k: v for k, v in (options or {}).items() if k != NEW_ROLLOUT_OPTION}
        obs, info = self.env.reset(seed=seed, options=opts or None)
        return self._convert(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._convert(obs), reward, terminated, truncated, info


@EnvConfig.register_subclass("argus_bench")
@dataclass
class ArgusBenchEnvConfig(EnvConfig):
    """``--env.type=argus_bench``: one ArgusBench task with its camera regime (see the module docstring)."""

    task: str | None = "pick_place"
    fps: int = 10
    cameras: str = "a"
    image_size: int = 64
    episode_length: int | None = None  # None: the task's own limit
    depth_unit: str = "mm"  # the unit the policy was trained with (LeRobot datasets: "mm")
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from argus.bench.env import STATE_NAMES
        from argus.bench.scene import CAMERA_NAMES
        from argus.bench.tasks import TASKS

        if self.task not in TASKS:
            raise ValueError(f"env.task must be one of {list(TASKS)}; got {self.task!r}")
        if self.cameras not in CAMERA_CHOICES:
            raise ValueError(f"env.cameras must be one of {list(CAMERA_CHOICES)}; got {self.cameras!r}")
        if int(self.image_size) < 16:
            raise ValueError(f"env.image_size must be >= 16 pixels; got {self.image_size}")
        if self.depth_unit not in ("m", "mm"):
            raise ValueError(f"env.depth_unit must be 'm' or 'mm'; got {self.depth_unit!r}")
        s = int(self.image_size)
        self.features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,)),
                         "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),)),
                         **{f"pixels/{c}": PolicyFeature(type=FeatureType.VISUAL, shape=(s, s, 3)) for c in CAMERA_NAMES}}
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, **{f"pixels/{c}": f"{OBS_IMAGES}.{c}" for c in CAMERA_NAMES}}

    @property
    def package_name(self) -> str:
        return GYM_NAMESPACE

    @property
    def gym_kwargs(self) -> dict:
        # episode_length, not max_episode_steps: gym.make would take that for its own TimeLimit wrapper
        return {"image_size": int(self.image_size), "cameras": self.cameras, "episode_length": self.episode_length,
                "render_mode": self.render_mode, "depth_unit": self.depth_unit}


GYM_NAMESPACE = "gym_argus_bench"


def make_env(task: str, image_size: int = 64, cameras: str = "a", episode_length: int | None = None,
             render_mode: str | None = "rgb_array", depth_unit: str = "mm") -> LeRobotBenchEnv:
    """The gym entry point of ``gym_argus_bench/<task>``, which LeRobot's ``EnvConfig.create_envs`` makes."""
    from argus.bench.env import TabletopEnv

    return LeRobotBenchEnv(TabletopEnv(task, image_size=image_size, cameras=cameras, max_episode_steps=episode_length,
                                       render_mode=render_mode), depth_unit)


def register_gym_envs() -> None:
    """``gym_argus_bench/pick_place`` and ``gym_argus_bench/stack`` (idempotent)."""
    from argus.bench.tasks import TASKS

    for task in TASKS:
        if f"{GYM_NAMESPACE}/{task}" not in gym.registry:
            gym.register(id=f"{GYM_NAMESPACE}/{task}", entry_point=make_env, kwargs={"task": task})


register_gym_envs()
