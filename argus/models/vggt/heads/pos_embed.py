"""Sinusoidal embeddings of a normalised UV grid, added to the DPT feature maps (official ``heads/utils``)."""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["create_uv_grid", "position_grid_to_embed", "make_sincos_pos_embed"]


def create_uv_grid(width: int, height: int, aspect_ratio: float, dtype: torch.dtype, device: torch.device) -> Tensor:
    """UV grid ``[height, width, 2]`` spanning ``(+-w/diag, +-h/diag)`` at the cell centres (MoGe style)."""
    diag = (aspect_ratio**2 + 1.0) ** 0.5
    span_x, span_y = aspect_ratio / diag, 1.0 / diag
    x = torch.linspace(
        -span_x * (width - 1) / width, span_x * (width - 1) / width, steps=width, dtype=dtype, device=device
    )
    y = torch.linspace(
        -span_y * (height - 1) / height, span_y * (height - 1) / height, steps=height, dtype=dtype, device=device
    )
    uu, vv = torch.meshgrid(x, y, indexing="xy")
    return torch.stack((uu, vv), dim=-1)


def make_sincos_pos_embed(embed_dim: int, pos: Tensor, omega_0: float = 100) -> Tensor:
    """``[M, embed_dim]`` = (sin, cos) of ``pos [M]`` times ``omega_0 ** (-2i / embed_dim)``.

    Frequencies and products are in float64 (float32 on MPS, which has no float64), as upstream.
    """
    wide = torch.float32 if pos.device.type == "mps" else torch.float64
    omega = torch.arange(embed_dim // 2, dtype=wide, device=pos.device)
    omega = omega / (embed_dim / 2.0)
    omega = 1.0 / omega_0**omega
    out = torch.einsum("m,d->md", pos.reshape(-1).to(wide), omega)
    return torch.cat([torch.sin(out), torch.cos(out)], dim=1).float()


def position_grid_to_embed(pos_grid: Tensor, embed_dim: int, omega_0: float = 100) -> Tensor:
    """``pos_grid [H, W, 2]`` -> ``[H, W, embed_dim]``: x in the first half, y in the second."""
    H, W, _ = pos_grid.shape
    flat = pos_grid.reshape(-1, 2)
    emb_x = make_sincos_pos_embed(embed_dim // 2, flat[:, 0], omega_0)
    emb_y = make_sincos_pos_embed(embed_dim // 2, flat[:, 1], omega_0)
    return torch.cat([emb_x, emb_y], dim=-1).view(H, W, embed_dim)
