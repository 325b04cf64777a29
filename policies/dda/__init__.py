"""3D Diffuser Actor head (configuration / modeling / processors), LeRobot layout: policy type ``argus_dda``."""

from policies.dda.configuration_dda import DDAConfig
from policies.dda.modeling_dda import DDAPolicy, DiffuserActorHead, farthest_point_sample

__all__ = ["DDAConfig", "DDAPolicy", "DiffuserActorHead", "farthest_point_sample"]
