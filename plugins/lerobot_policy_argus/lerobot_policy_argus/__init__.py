"""LeRobot plugin of the ARGUS project: it only registers what lives in the project.

- ``--policy.type=argus_dp`` / ``argus_dda`` (and ``--policy.path=<pretrained_model>``): the project's heads,
  :class:`policies.dp.DiffusionPolicyHead` and :class:`policies.dda.DiffuserActorHead`, with their processors
  (:mod:`policies.processor`; LeRobot finds them by naming convention from the config classes).
- the processor steps ``argus_calibration``, ``argus_depth_to_metres`` and ``argus_canonical_view`` (the ARGUS view
  for LeRobot's other policies), and the calibration-keeping converter for pipelines LeRobot reloads.
- ``--env.type=argus_bench``: the benchmark's tasks for ``lerobot-eval`` (:mod:`lerobot_policy_argus.env_argus_bench`).

LeRobot's scripts import this package (distribution name ``lerobot_policy_*``).
"""

from lerobot_policy_argus.env_argus_bench import ArgusBenchEnvConfig  # registers --env.type=argus_bench
from policies.dda.configuration_dda import DDAConfig  # registers --policy.type=argus_dda
from policies.dp.configuration_dp import DPConfig  # registers --policy.type=argus_dp
from policies.processor import ArgusCanonicalViewStep, CalibrationStep, DepthToMetresStep, use_calibration_converter

use_calibration_converter()

__all__ = ["ArgusBenchEnvConfig", "ArgusCanonicalViewStep", "CalibrationStep", "DDAConfig", "DPConfig", "DepthToMetresStep"]
