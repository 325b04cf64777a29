"""LeRobot plugin: ``--policy.type=argus_diffusion``, Diffusion Policy on the ARGUS canonical view, the
``argus_canonical_view`` processor step (the same view for LeRobot's other policies) and
``--env.type=argus_bench``, the benchmark's tasks for ``lerobot-eval``.

LeRobot's scripts import this package (distribution name ``lerobot_policy_*``); code that builds the
policy itself imports it first (``import lerobot_policy_argus``).
"""

from lerobot_policy_argus.configuration_argus_diffusion import CANONICAL_KEY, ArgusDiffusionConfig
from lerobot_policy_argus.env_argus_bench import ArgusBenchEnvConfig  # registers --env.type=argus_bench
from lerobot_policy_argus.processor_argus_diffusion import ArgusCanonicalViewStep  # registers the processor step

__all__ = ["CANONICAL_KEY", "ArgusBenchEnvConfig", "ArgusCanonicalViewStep", "ArgusDiffusionConfig"]
