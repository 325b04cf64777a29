"""Diffusion Policy head (configuration / modeling / processors), LeRobot layout: policy type ``argus_dp``."""

from policies.dp.configuration_dp import DPConfig
from policies.dp.modeling_dp import DiffusionPolicyHead, DPPolicy

__all__ = ["DPConfig", "DPPolicy", "DiffusionPolicyHead"]
