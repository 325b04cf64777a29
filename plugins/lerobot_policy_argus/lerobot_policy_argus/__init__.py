"""LeRobot plugin: ``--policy.type=argus_diffusion``, Diffusion Policy on the ARGUS canonical view.

LeRobot's scripts import this package (distribution name ``lerobot_policy_*``); code that builds the
policy itself imports it first (``import lerobot_policy_argus``).
"""

from lerobot_policy_argus.configuration_argus_diffusion import CANONICAL_KEY, ArgusDiffusionConfig

__all__ = ["CANONICAL_KEY", "ArgusDiffusionConfig"]
