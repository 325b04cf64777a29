"""DP3's point encoder (Ze et al., RSS 2024, "3D Diffusion Policy", the "DP3Encoder"), re-implemented.

A per-point MLP 3 -> 64 -> 128 -> 256 (each Linear, LayerNorm, ReLU), a max-pool over the points, then
Linear + LayerNorm to a compact 64-d scene feature; xyz only (DP3's default, no colour). DP3 min-max
normalises the cloud to [-1, 1] per axis from the dataset; here the workspace box the cloud is cropped to
plays that role (a fixed map, the same for every dataset of a benchmark). Padded / invalid points (``mask``
False) are left out of the pool; a cloud with no valid point pools to 0 (a finite feature, no NaN).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["DP3Encoder", "DP3_HIDDEN", "DP3_FEATURE_DIM"]

DP3_HIDDEN = (64, 128, 256)
"""Widths of DP3's per-point MLP."""
DP3_FEATURE_DIM = 64
"""DP3's scene feature size (its ``encoder_output_dim``)."""


class DP3Encoder(nn.Module):
    """``points [..., N, 3]`` (metres) with ``mask [..., N]`` -> scene feature ``[..., out_dim]``.

    Args:
        out_dim: feature size (DP3: 64).
        box: ``[2, 3]`` low / high corners mapped to [-1, 1] per axis (None: metres as they are).
    """

    def __init__(self, out_dim: int = DP3_FEATURE_DIM, box: Tensor | None = None) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = 3
        for width in DP3_HIDDEN:
            layers += [nn.Linear(prev, width), nn.LayerNorm(width), nn.ReLU()]
            prev = width
        self.mlp = nn.Sequential(*layers)
        self.projection = nn.Sequential(nn.Linear(prev, int(out_dim)), nn.LayerNorm(int(out_dim)))
        self.out_dim = int(out_dim)
        if box is not None:
            box = torch.as_tensor(box, dtype=torch.float32)
            centre, half = (box[0] + box[1]) / 2, ((box[1] - box[0]) / 2).clamp(min=1e-3)  # a flat box: no blow-up
        else:
            centre, half = torch.zeros(3), torch.ones(3)
        self.register_buffer("centre", centre, persistent=False)
        self.register_buffer("half_extent", half, persistent=False)

    def forward(self, points: Tensor, mask: Tensor) -> Tensor:
        if points.shape[-1] != 3 or mask.shape != points.shape[:-1]:
            raise ValueError(f"points must be [..., N, 3] with mask [..., N]; got points {list(points.shape)}, mask {list(mask.shape)}")
        x = (points - self.centre) / self.half_extent
        x = torch.where(mask[..., None], x, torch.zeros_like(x))  # invalid slots may hold anything: keep them finite
        f = self.mlp(x)
        f = f.masked_fill(~mask[..., None], torch.finfo(f.dtype).min).amax(dim=-2)
        f = torch.where(mask.any(-1)[..., None], f, torch.zeros_like(f))
        return self.projection(f)
