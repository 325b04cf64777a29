"""VGGT prediction heads: camera (iterative adaLN refinement), DPT (depth / points), track (optional)."""

from argus.models.vggt.heads.camera import CameraHead
from argus.models.vggt.heads.dpt import DPTHead
from argus.models.vggt.heads.track import TrackHead

__all__ = ["CameraHead", "DPTHead", "TrackHead"]
