"""Policy heads on ARGUS and baseline preprocessing (LeRobot-style configuration / modeling).

- :mod:`policies.dp`: Diffusion Policy on LeRobot 0.6's modules (``preprocess=argus|none|kyc|vista_depth``).
- :mod:`policies.dda`: 3D Diffuser Actor (sensor depth or ARGUS's aligned cloud).
- :mod:`policies.base`: what the heads share as LeRobot policies (``argus_dp`` / ``argus_dda``);
  :mod:`policies.processor`: their LeRobot processor pipelines; :mod:`policies.export`: the
  ``pretrained_model/`` folder train.py writes beside its checkpoints.
- :mod:`policies.preprocess`: the preprocessing variants; :mod:`policies.training`: the loop behind
  ``train.py``; :mod:`policies.evaluation`: ``eval.py``; :mod:`policies.synthetic`: a tiny dataset.

Importing the package registers the heads' config schemas with Hydra (:mod:`policies.hydra_schemas`;
``configs/policy/*.yaml`` build on them).
"""

from policies import hydra_schemas  # noqa: F401 - registers schema/policy/{dp,dda} with Hydra
from policies.factory import make_policy

__all__ = ["make_policy"]
