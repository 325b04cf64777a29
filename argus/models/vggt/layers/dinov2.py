"""The DINOv2 ViT-with-registers patch embedding of the VGGT aggregator.

Only what VGGT uses is kept: conv patchify, class token, learned position embedding (bicubic
interpolation with antialias to other grids, ``interpolate_offset = 0``), registers after the class
token, pre-norm blocks with LayerScale (LayerNorm eps 1e-6) and the final norm. The output is the
normalised patch tokens (``x_norm_patchtokens`` of the official code).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from argus.models.vggt.layers.block import Block

__all__ = ["PatchEmbed", "DinoVisionTransformer"]


class PatchEmbed(nn.Module):
    """``[N, 3, H, W] -> [N, (H/p)*(W/p), C]`` by a stride-p conv (parameter ``proj``)."""

    def __init__(self, patch_size: int, embed_dim: int, in_chans: int = 3) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.proj = nn.Conv2d(in_chans, embed_dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: Tensor) -> Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)


class DinoVisionTransformer(nn.Module):
    """DINOv2 ViT with registers, as built by VGGT (``block_chunks=0``, ``init_values=1.0``).

    Args:
        img_size: training size; the position embedding has ``(img_size // patch_size) ** 2 + 1`` entries.
        patch_size: patch size p.
        embed_dim, depth, num_heads, mlp_ratio: ViT sizes.
        num_register_tokens: register tokens inserted after the class token.
        interpolate_antialias: antialias in the bicubic position-embedding interpolation (True in VGGT).
    """

    def __init__(
        self,
        img_size: int,
        patch_size: int,
        embed_dim: int,
        depth: int,
        num_heads: int,
        mlp_ratio: float,
        num_register_tokens: int,
        init_values: float = 1.0,
        interpolate_antialias: bool = True,
    ) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.num_register_tokens = num_register_tokens
        self.interpolate_antialias = interpolate_antialias
        n = (img_size // patch_size) ** 2
        self.patch_embed = PatchEmbed(patch_size, embed_dim)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, embed_dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, n + 1, embed_dim))
        self.register_tokens = (
            nn.Parameter(torch.zeros(1, num_register_tokens, embed_dim)) if num_register_tokens else None
        )
        self.blocks = nn.ModuleList(
            [Block(embed_dim, num_heads, mlp_ratio, init_values=init_values, norm_eps=1e-6) for _ in range(depth)]
        )
        self.norm = nn.LayerNorm(embed_dim, eps=1e-6)
        # Unused at inference (masked-image training); kept so the checkpoint loads strictly.
        self.mask_token = nn.Parameter(torch.zeros(1, embed_dim), requires_grad=False)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.normal_(self.cls_token, std=1e-6)
        if self.register_tokens is not None:
            nn.init.normal_(self.register_tokens, std=1e-6)

    def interpolate_pos_encoding(self, h: int, w: int, dtype: torch.dtype) -> Tensor:
        """Position embedding ``[1, 1 + hp*wp, C]`` for an ``h x w`` image (bicubic, antialias, by size)."""
        hp, wp = h // self.patch_size, w // self.patch_size
        n = self.pos_embed.shape[1] - 1
        m = int(round(n**0.5))
        if hp * wp == n and hp == wp:
            return self.pos_embed
        pos = self.pos_embed.float()
        cls_pos, patch_pos = pos[:, :1], pos[:, 1:]
        dim = pos.shape[-1]
        patch_pos = F.interpolate(
            patch_pos.reshape(1, m, m, dim).permute(0, 3, 1, 2),
            size=(hp, wp),
            mode="bicubic",
            antialias=self.interpolate_antialias,
        )
        patch_pos = patch_pos.permute(0, 2, 3, 1).reshape(1, hp * wp, dim)
        return torch.cat((cls_pos, patch_pos), dim=1).to(dtype)

    def forward(self, x: Tensor) -> Tensor:
        """``x [N, 3, H, W]`` (ImageNet-normalised) -> normalised patch tokens ``[N, (H/p)*(W/p), C]``."""
        N, _, H, W = x.shape
        t = self.patch_embed(x)
        t = torch.cat((self.cls_token.expand(N, -1, -1), t), dim=1)
        t = t + self.interpolate_pos_encoding(H, W, t.dtype)
        if self.register_tokens is not None:
            t = torch.cat((t[:, :1], self.register_tokens.expand(N, -1, -1), t[:, 1:]), dim=1)
        for blk in self.blocks:
            t = blk(t)
        t = self.norm(t)
        return t[:, 1 + self.num_register_tokens :]
