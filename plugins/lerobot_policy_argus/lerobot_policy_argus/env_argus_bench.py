"""The ArgusBench tasks as a LeRobot environment: ``lerobot-eval --env.type=argus_bench``.

    lerobot-eval --policy.path=<pretrained_model> --env.type=argus_bench --env.task=pick_place --env.cameras=c \
        --eval.n_episodes=10 --eval.batch_size=5
    lerobot-eval --policy.path=<pretrained_model> --env.type=argus_bench --env.task=pick-place-v3 --env.cameras=c ...

``task``: any task of either benchmark, the project's tabletop (``pick_place``, ``stack``) or Meta-World with
the study's cameras (``pick-place-v3``, ...; LeRobot's own ``--env.type=metaworld`` has neither the camera
regions nor calibration); the action and state sizes and the control rate follow the task's benchmark.

``cameras``: a region ``a``-``e`` (each episode draws a new camera pair in it, as the study does), ``fixed``
(region (a)'s two training cameras) or ``diverse``. LeRobot's rollout keeps ``pixels`` and ``agent_pos``
and passes other array keys through as ``observation.<key>``; the wrapper below therefore hands out
``depth.<cam>`` (-> ``observation.depth.<cam>``, in ``depth_unit``) and the calibration of the episode's
cameras as ``camera.<cam>.K`` / ``camera.<cam>.T_world_cam`` (-> ``observation.camera.<cam>.*``, which the
ARGUS view reads like a dataset's ``camera.*`` columns). Seeds come from ``lerobot-eval``'s ``--seed``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

CAMERA_CHOICES = ("a", "b", "c", "d", "e", "fixed", "diverse")


@EnvConfig.register_subclass("argus_bench")
@dataclass
class ArgusBenchEnvConfig(EnvConfig):
    """``--env.type=argus_bench``: one ArgusBench task with its camera regime (see the module docstring)."""

    task: str | None = "pick_place"
    fps: int | None = None  # None: the benchmark's control rate (tabletop 10 Hz, Meta-World 40 Hz)
    cameras: str = "a"
    image_size: int = 64
    episode_length: int | None = None  # None: the task's own limit
    depth_unit: str = "mm"  # the unit the policy was trained with (LeRobot datasets: "mm")
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from argus_bench import BENCHMARK_TASKS, benchmark_of
        from argus_bench.cameras import CAMERA_NAMES

        known = [t for tasks in BENCHMARK_TASKS.values() for t in tasks]
        if self.task not in known:
            raise ValueError(f"env.task must be one of {known}; got {self.task!r}")
        if benchmark_of(self.task) == "tabletop":
            from argus_bench.tabletop.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES
        else:
            from argus_bench.metaworld.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES
        if self.cameras not in CAMERA_CHOICES:
            raise ValueError(f"env.cameras must be one of {list(CAMERA_CHOICES)}; got {self.cameras!r}")
        if int(self.image_size) < MIN_IMAGE_PX:
            raise ValueError(f"env.image_size must be >= {MIN_IMAGE_PX} pixels; got {self.image_size}")
        if self.depth_unit not in ("m", "mm"):
            raise ValueError(f"env.depth_unit must be 'm' or 'mm'; got {self.depth_unit!r}")
        if self.fps is None:
            self.fps = int(CONTROL_HZ)
        s = int(self.image_size)
        self.features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(ACTION_NAMES),)),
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
                "render_mode": self.render_mode, "depth_unit": self.depth_unit, "layout": "lerobot"}


from argus_bench import GYM_NAMESPACE, register_envs  # noqa: E402  (imports no simulator)
from argus_bench.cameras import MIN_IMAGE_PX  # noqa: E402

register_envs()
