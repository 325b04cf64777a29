"""ARGUS: viewpoint-robust robot learning by re-rendering observations from a canonical camera.

Pipeline (one differentiable ``nn.Module``, :class:`ARGUS`):

1. :mod:`argus.reconstruction`: a frozen 3D model (VGGT) or sensor depth -> per-view point maps;
2. :mod:`argus.align`: metric scale from the camera baseline ratio and the known extrinsics move
   the cloud into the robot base frame (the paper's equation 1);
3. :mod:`argus.render`: soft z-buffer splatting from one fixed :class:`CanonicalCamera`.
"""

from argus import align, geometry, reconstruction, render
from argus.camera import CanonicalCamera
from argus.layer import ARGUS, ARGUSOutput, FeatureEncoder

__all__ = ["ARGUS", "ARGUSOutput", "CanonicalCamera", "FeatureEncoder", "align", "geometry", "reconstruction", "render"]
__version__ = "0.1.0"
