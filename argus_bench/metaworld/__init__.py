"""Meta-World v3 as the second benchmark: seeded MT1 layouts, two calibrated RGB-D cameras per episode,
five camera regions, Meta-World's scripted experts; see ``docs/metaworld.md``.

Importing this package imports MuJoCo and Meta-World (after :mod:`argus_bench._gl` chose a headless
``MUJOCO_GL``, if none was set); the gym ids live in :mod:`argus_bench`.
"""

from __future__ import annotations

from argus_bench import _gl  # noqa: F401  (must run before mujoco is imported)
from argus_bench.metaworld.cameras import BAND, FIXED_SPHERICAL, REGIMES, REGIONS, resolve_cameras, sample_pair
from argus_bench.metaworld.env import ACTION_NAMES, CONTROL_HZ, STATE_NAMES, SUBSTEPS, VISUAL, MetaWorldEnv
from argus_bench.metaworld.tasks import MAX_EPISODE_STEPS, TASK_INSTRUCTIONS, TASKS, WORKING_BOXES, MetaWorldExpert

__all__ = [
    "ACTION_NAMES",
    "BAND",
    "CONTROL_HZ",
    "FIXED_SPHERICAL",
    "MAX_EPISODE_STEPS",
    "MetaWorldEnv",
    "MetaWorldExpert",
    "REGIMES",
    "REGIONS",
    "STATE_NAMES",
    "SUBSTEPS",
    "TASKS",
    "TASK_INSTRUCTIONS",
    "VISUAL",
    "WORKING_BOXES",
    "resolve_cameras",
    "sample_pair",
]
