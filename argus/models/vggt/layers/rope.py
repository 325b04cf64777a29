"""2D rotary position embedding (RoPE) of the VGGT aggregator.

The head dimension is split in two halves: the first half is rotated by the token's row (y)
position, the second by its column (x) position. Within a half, features are paired as
``(i, i + d/2)`` ("rotate half" layout) with frequencies ``base ** (-2j / d)``.

The official module looks its cos/sin tables up per call with ``F.embedding`` and sizes them from
``int(positions.max())``; here the tables are gathered once per forward for the fixed token
layout (same values, same arithmetic), which keeps the forward free of host syncs for
``torch.compile``.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["RopeTables", "rope_tables", "apply_rope_2d", "patch_positions"]


class RopeTables(NamedTuple):
    """Per-token cos/sin for both axes, each ``[1, 1, N, d]`` (broadcast over batch and heads)."""

    cos_y: Tensor
    sin_y: Tensor
    cos_x: Tensor
    sin_x: Tensor

    def repeat_tokens(self, n: int) -> RopeTables:
        """Tables for ``n`` sequences laid end to end along the token axis (global attention)."""
        return RopeTables(*(t.repeat(1, 1, n, 1) for t in self))


def patch_positions(h: int, w: int, num_special: int, device: torch.device | None = None) -> Tensor:
    """Integer ``(y, x)`` positions ``[num_special + h*w, 2]`` of one frame's tokens.

    Patch tokens get ``(row + 1, col + 1)`` in row-major order; the special (camera and register)
    tokens in front get ``(0, 0)``, as in the official aggregator.
    """
    ys = torch.arange(h, device=device)
    xs = torch.arange(w, device=device)
    grid = torch.cartesian_prod(ys, xs) + 1
    special = torch.zeros(num_special, 2, dtype=grid.dtype, device=device)
    return torch.cat([special, grid], dim=0)


def rope_tables(
    positions: Tensor, head_dim: int, base: float, max_pos: int, dtype: torch.dtype = torch.float32
) -> RopeTables:
    """Gather cos/sin tables for ``positions [N, 2]`` (y, x) and a head of width ``head_dim``.

    Args:
        positions: ``[N, 2]`` integer (y, x) positions.
        head_dim: attention head width; each axis uses ``head_dim // 2`` features.
        base: RoPE base frequency (100 in VGGT).
        max_pos: table length (> every position).
        dtype: dtype of the tables (the dtype of q/k at the point of rotation).
    """
    d = head_dim // 2
    exponents = torch.arange(0, d, 2, device=positions.device).float() / d
    inv_freq = 1.0 / (base**exponents)
    t = torch.arange(max_pos, device=positions.device, dtype=inv_freq.dtype)
    angles = torch.einsum("i,j->ij", t, inv_freq).to(dtype)
    angles = torch.cat((angles, angles), dim=-1)
    cos, sin = angles.cos().to(dtype), angles.sin().to(dtype)
    y, x = positions[:, 0], positions[:, 1]
    g = lambda table, idx: F.embedding(idx, table)[None, None]  # noqa: E731
    return RopeTables(g(cos, y), g(sin, y), g(cos, x), g(sin, x))


def _rotate_half(x: Tensor) -> Tensor:
    d = x.shape[-1]
    x1, x2 = x[..., : d // 2], x[..., d // 2 :]
    return torch.cat((-x2, x1), dim=-1)


def apply_rope_2d(tokens: Tensor, tables: RopeTables) -> Tensor:
    """Rotate ``tokens [B, heads, N, head_dim]`` by their 2D positions.

    Returns a tensor of the same shape: ``t * cos + rotate_half(t) * sin`` on each half.
    """
    ty, tx = tokens.chunk(2, dim=-1)
    cy, sy, cx, sx = (t.to(tokens.dtype) for t in tables)
    ty = (ty * cy) + (_rotate_half(ty) * sy)
    tx = (tx * cx) + (_rotate_half(tx) * sx)
    return torch.cat((ty, tx), dim=-1)
