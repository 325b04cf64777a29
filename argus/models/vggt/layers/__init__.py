"""Building blocks of VGGT: attention with QK-norm and 2D RoPE, LayerScale blocks, DINOv2 patch embedding."""

from argus.models.vggt.layers.attention import Attention
from argus.models.vggt.layers.block import Block, LayerScale, Mlp
from argus.models.vggt.layers.dinov2 import DinoVisionTransformer, PatchEmbed
from argus.models.vggt.layers.rope import RopeTables, apply_rope_2d, patch_positions, rope_tables

__all__ = [
    "Attention",
    "Block",
    "LayerScale",
    "Mlp",
    "DinoVisionTransformer",
    "PatchEmbed",
    "RopeTables",
    "apply_rope_2d",
    "patch_positions",
    "rope_tables",
]
