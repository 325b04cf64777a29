"""The policy heads, LeRobot-style (configuration / modeling / processor per head), on ARGUS and baseline preprocessing.

- :mod:`policies.dp`: Diffusion Policy on LeRobot 0.6's modules (``preprocess=argus|none|kyc|vista_depth``).
- :mod:`policies.dda`: 3D Diffuser Actor (sensor depth or ARGUS's aligned cloud).
- :mod:`policies.base`: what the heads share as LeRobot policies (``argus_dp`` / ``argus_dda``);
  :mod:`policies.preprocess`: the preprocessing variants; :mod:`policies.lerobot_pipeline`: their LeRobot
  processor pipelines; :mod:`policies.weights`: state dicts without the frozen reconstruction, EMA pairs, strict load;
  :mod:`policies.stats` / :mod:`policies.features`: normalisation statistics and the streams a head reads.

Training, evaluation and checkpoints are the run machinery's (:mod:`runner`), above the heads.
"""

from policies.dda import DDAConfig, DDAPolicy, DiffuserActorHead
from policies.dp import DiffusionPolicyHead, DPConfig, DPPolicy

__all__ = ["DDAConfig", "DDAPolicy", "DPConfig", "DPPolicy", "DiffuserActorHead", "DiffusionPolicyHead"]
