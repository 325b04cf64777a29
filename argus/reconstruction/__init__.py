"""Reconstruction backends: RGB(-D) views -> per-view point maps in the backend's own frame.

``DepthReconstruction`` (sensor/simulator depth, optionally emulating a learned model's frame and
scale) and ``VGGTReconstruction`` (the frozen VGGT model) share :class:`Reconstruction`'s
interface and :class:`ReconstructionOutput`, so alignment treats them alike.
"""

from __future__ import annotations

from typing import Any

from argus.reconstruction.base import Reconstruction, ReconstructionOutput
from argus.reconstruction.depth import DepthReconstruction

__all__ = ["Reconstruction", "ReconstructionOutput", "DepthReconstruction", "VGGTReconstruction"]


def __getattr__(name: str) -> Any:
    # VGGT pulls in the model code; import it only when asked for.
    if name == "VGGTReconstruction":
        from argus.reconstruction.vggt import VGGTReconstruction

        return VGGTReconstruction
    raise AttributeError(f"module 'argus.reconstruction' has no attribute {name!r}")
