"""ARGUS viewpoint benchmark: MuJoCo tabletop tasks, scripted experts, RGB-D cameras anywhere.

See ``docs/benchmark.md``. Importing this package picks a headless ``MUJOCO_GL`` if unset and
registers the gymnasium ids ``ArgusBench/PickPlace-v0`` and ``ArgusBench/Stack-v0``.
"""

from __future__ import annotations

from argus.bench import _gl  # noqa: F401  (must run before mujoco is imported)
from argus.bench.cameras import BAND, FIXED_POSES, REGIMES, REGIONS, CameraPose, CameraSampler
from argus.bench.env import ACTION_NAMES, CONTROL_HZ, ENV_IDS, STATE_NAMES, TabletopEnv, register_envs
from argus.bench.tasks import TASK_INSTRUCTIONS, TASKS

register_envs()

__all__ = [
    "ACTION_NAMES",
    "BAND",
    "CONTROL_HZ",
    "CameraPose",
    "CameraSampler",
    "ENV_IDS",
    "FIXED_POSES",
    "REGIMES",
    "REGIONS",
    "STATE_NAMES",
    "TASKS",
    "TASK_INSTRUCTIONS",
    "TabletopEnv",
    "register_envs",
]
