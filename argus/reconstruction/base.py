"""The interface every reconstruction backend implements.

A backend turns V calibrated (or uncalibrated) RGB views into per-view point maps *in its own
frame and scale*. For a learned model such as VGGT that frame is its first input camera and the
scale is unknown; :mod:`argus.align` brings the output into the metric robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import torch
from torch import Tensor, nn


@dataclass
class ReconstructionOutput:
    """Per-view reconstruction in the backend's frame ("model frame") and scale.

    Shapes: B batch, V views, h x w the backend's output resolution (may differ from the input).

    Attributes:
        points: ``[B, V, h, w, 3]`` point map in the model frame.
        confidence: ``[B, V, h, w]`` higher is better (VGGT: ``1 + exp(x)``, >= 1; sensor depth: 1).
        colors: ``[B, V, h, w, 3]`` RGB in [0, 1] of each point.
        T_model_cam: ``[B, V, 4, 4]`` predicted camera-to-model poses (OpenCV axes).
        valid: ``[B, V, h, w]`` bool, False where the backend has no measurement.
        depth: ``[B, V, h, w]`` z-depth along each view's optical axis, in model scale, or None.
        intrinsics: ``[B, V, 3, 3]`` the *known* input intrinsics updated to the h x w output grid
            (resize / crop / pad applied), so the known calibration stays usable by alignment.
        pred_intrinsics: ``[B, V, 3, 3]`` intrinsics the backend predicted for h x w, or None.
        metric_world: True when the output already is metric and in the world frame (sensor depth
            with known extrinsics); alignment is then the identity.
        features: optional ``[B, V, h, w, C]`` learned per-pixel features to splat.
    """

    points: Tensor
    confidence: Tensor
    colors: Tensor
    T_model_cam: Tensor
    valid: Tensor
    depth: Tensor | None = None
    intrinsics: Tensor | None = None
    pred_intrinsics: Tensor | None = None
    metric_world: bool = False
    features: Tensor | None = None

    def to(self, *args, **kwargs) -> ReconstructionOutput:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.to(*args, **kwargs) if isinstance(v, Tensor) and v.is_floating_point() else v
        return ReconstructionOutput(**out)


class Reconstruction(nn.Module):
    """Base class: a *frozen* backend. Subclasses implement :meth:`reconstruct`.

    ``forward(images, intrinsics, extrinsics, depth=None)`` takes images ``[B, V, 3, H, W]`` in
    [0, 1], known intrinsics ``[B, V, 3, 3]`` and extrinsics ``T_world_cam [B, V, 4, 4]``; a
    backend that does not use the calibration (VGGT) still passes the intrinsics through, resized
    to its output grid, so that alignment can use them.
    """

    #: whether the backend needs ``depth`` in forward
    needs_depth: bool = False

    def identity(self) -> dict[str, Any]:
        """What determines this backend's weights: rebuilt from its config, a checkpoint of a policy
        around it need not store them (``reloadable``) but records this to refuse another backend."""
        return {"class": f"{type(self).__module__}.{type(self).__qualname__}", "weights": None}

    @property
    def reloadable(self) -> bool:
        """True when the config alone rebuilds the same weights (no parameters, or a named weights file)."""
        return not any(True for _ in self.parameters())

    def train(self, mode: bool = True) -> Reconstruction:
        # Frozen by design: stays in eval mode whatever the parent module does.
        return super().train(False)

    def forward(
        self, images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None = None
    ) -> ReconstructionOutput:
        with torch.no_grad():
            return self.reconstruct(images, intrinsics, extrinsics, depth)

    def reconstruct(
        self, images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None
    ) -> ReconstructionOutput:
        raise NotImplementedError
