"""Soft z-buffer compositor: blends rasterized fragments into features, alpha and depth."""

from __future__ import annotations

import torch
from torch import Tensor

from argus.render.rasterize import Fragments

__all__ = ["soft_zbuffer"]


def soft_zbuffer(
    frags: Fragments,
    features: Tensor,
    temperature: float = 0.01,
    background: Tensor | float = 0.0,
    background_weight: float = 1e-2,
) -> tuple[Tensor, Tensor, Tensor]:
    """Blend fragments with soft occlusion.

    Coverage comes from the footprints alone; colour and depth from a softmax over depth, where
    each fragment gets ``a = w * exp(-(z - z_near) / temperature)`` and ``z_near`` is the nearest
    depth at its pixel, so weights fall off exponentially behind the visible surface:

        alpha   = sum w / (sum w + beta)
        feature = alpha * (sum a f / sum a) + (1 - alpha) * bg
        depth   = sum a z / sum a   (0 where nothing lands, the project's "no measurement")

    Keeping coverage out of the depth softmax matters at occlusion edges: a near point that barely
    touches a pixel must not erase the well-covered surface behind it (that leaves a dark rim).
    ``z_near`` cancels in both ratios; it only keeps ``exp`` in range.

    Args:
        frags: from :func:`argus.render.rasterize.rasterize_points`.
        features: ``[B * N, C]`` per-point features, flat like ``frags.point``.
        temperature: depth softness in scene units (metres after alignment).
        background: scalar or ``[C]`` background feature.
        background_weight: beta above, > 0; smaller gives harder silhouettes.
    Returns:
        features ``[B, C, H, W]``, alpha ``[B, 1, H, W]``, depth ``[B, 1, H, W]``.
    """
    B, H, W = frags.shape
    C = features.shape[-1]
    P = B * H * W
    dev, dt = features.device, features.dtype
    z, w = frags.z.to(dt), frags.weight.to(dt)
    z_near = torch.full((P,), float("inf"), device=dev, dtype=dt)
    z_near = z_near.scatter_reduce(0, frags.pixel, z.detach(), reduce="amin")
    a = w * torch.exp((z_near.index_select(0, frags.pixel) - z) / temperature)
    # Features and the three scalar sums accumulate separately: no [M, C + 3] concatenation per call.
    sum_af = torch.zeros(P, C, device=dev, dtype=dt).index_add(0, frags.pixel, features.index_select(0, frags.point) * a[:, None])
    sums = torch.zeros(P, 3, device=dev, dtype=dt).index_add(0, frags.pixel, torch.stack([a, a * z, w], dim=-1))
    sum_a, sum_az, sum_w = sums.unbind(-1)
    bg = torch.as_tensor(background, device=dev, dtype=dt).expand(C)
    hit = sum_a > 0
    safe = torch.where(hit, sum_a, torch.ones_like(sum_a))
    alpha = sum_w / (sum_w + background_weight)
    feat = alpha[:, None] * (sum_af / safe[:, None]) + (1 - alpha)[:, None] * bg
    depth = torch.where(hit, sum_az / safe, torch.zeros_like(sum_a))
    to_img = lambda x: x.view(B, H, W, -1).permute(0, 3, 1, 2)  # noqa: E731
    return to_img(feat), to_img(alpha), to_img(depth)
