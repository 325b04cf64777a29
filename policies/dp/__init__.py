"""Diffusion Policy head (configuration / modeling), LeRobot layout."""

from policies.dp.configuration_dp import DPConfig
from policies.dp.modeling_dp import DiffusionPolicyHead

__all__ = ["DPConfig", "DiffusionPolicyHead"]
