"""The project's MuJoCo tabletop: a mocap parallel gripper, pick_place and stack, RGB-D cameras anywhere.

See ``docs/benchmark.md``. Importing this package imports MuJoCo (after :mod:`argus_bench._gl` chose a
headless ``MUJOCO_GL``, if none was set); the gym ids live in :mod:`argus_bench`.
"""

from __future__ import annotations

from argus_bench import _gl  # noqa: F401  (must run before mujoco is imported)
from argus_bench.tabletop.cameras import BAND, FIXED_POSES, REGIMES, REGIONS, CameraPose, CameraSampler
from argus_bench.tabletop.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES, TabletopEnv
from argus_bench.tabletop.tasks import TASK_INSTRUCTIONS, TASKS

__all__ = [
    "ACTION_NAMES",
    "BAND",
    "CONTROL_HZ",
    "CameraPose",
    "CameraSampler",
    "FIXED_POSES",
    "REGIMES",
    "REGIONS",
    "STATE_NAMES",
    "TASKS",
    "TASK_INSTRUCTIONS",
    "TabletopEnv",
]
