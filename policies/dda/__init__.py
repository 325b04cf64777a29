"""3D Diffuser Actor head (configuration / modeling), LeRobot layout."""

from policies.dda.configuration_dda import DDAConfig
from policies.dda.modeling_dda import DiffuserActorHead, farthest_point_sample

__all__ = ["DDAConfig", "DiffuserActorHead", "farthest_point_sample"]
