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

    Each fragment gets ``a = w * exp(-(z - z_near) / temperature)`` where ``z_near`` is the nearest
    depth at its pixel: weights fall off exponentially with the distance behind the visible
    surface. The background joins as one more fragment of weight ``background_weight``:

        feature = (sum a f + beta * bg) / (sum a + beta),   alpha = sum a / (sum a + beta),
        depth   = sum a z / sum a   (0 where nothing lands, the project's "no measurement").

    ``z_near`` cancels in the feature and depth ratios (it keeps ``exp`` in range there) but not in
    alpha, so it stays in the graph; ``scatter_reduce``'s amin routes its gradient to the nearest point.

    Args:
        frags: from :func:`argus.render.rasterize.rasterize_points`.
        features: ``[B * N, C]`` per-point features, flat like ``frags.point``.
        temperature: depth softness in scene units (metres after alignment).
        background: scalar or ``[C]`` background feature.
        background_weight: beta above; smaller gives harder silhouettes.
    Returns:
        features ``[B, C, H, W]``, alpha ``[B, 1, H, W]``, depth ``[B, 1, H, W]``.
    """
    B, H, W = frags.shape
    C = features.shape[-1]
    P = B * H * W
    dev, dt = features.device, features.dtype
    z = frags.z.to(dt)
    z_near = torch.full((P,), float("inf"), device=dev, dtype=dt)
    z_near = z_near.scatter_reduce(0, frags.pixel, z, reduce="amin")
    a = frags.weight.to(dt) * torch.exp((z_near[frags.pixel] - z) / temperature)
    # One gather of [f, 1] per fragment; z rides along as its own column.
    f1 = torch.cat([features, features.new_ones(features.shape[0], 1)], dim=-1)
    vals = torch.cat([f1[frags.point] * a[:, None], (a * z)[:, None]], dim=-1)
    acc = torch.zeros(P, C + 2, device=dev, dtype=dt).index_add(0, frags.pixel, vals)
    sum_af, sum_a, sum_az = acc[:, :C], acc[:, C], acc[:, C + 1]
    bg = torch.as_tensor(background, device=dev, dtype=dt).expand(C)
    denom = sum_a + background_weight
    feat = (sum_af + background_weight * bg) / denom[:, None]
    alpha = sum_a / denom
    hit = sum_a > 0
    depth = torch.where(hit, sum_az / torch.where(hit, sum_a, torch.ones_like(sum_a)), torch.zeros_like(sum_a))
    to_img = lambda x: x.view(B, H, W, -1).permute(0, 3, 1, 2)  # noqa: E731
    return to_img(feat), to_img(alpha), to_img(depth)
