"""Policy heads on ARGUS and baseline preprocessing (LeRobot-style configuration / modeling).

- :mod:`policies.dp`: Diffusion Policy on LeRobot 0.6's modules (``preprocess=argus|none|kyc|vista_depth``).
- :mod:`policies.dda`: 3D Diffuser Actor (sensor depth or ARGUS's aligned cloud).
- :mod:`policies.preprocess`: the preprocessing variants; :mod:`policies.training`: the loop behind
  ``train.py``; :mod:`policies.evaluation`: ``eval.py``; :mod:`policies.synthetic`: a tiny dataset.
"""

from policies.factory import make_policy

__all__ = ["make_policy"]
