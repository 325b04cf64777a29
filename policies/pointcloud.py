"""Scene points from sensor depth for the point-cloud heads (3D Diffuser Actor, DP3): lifting, box crop, FPS.

Parameter-free and batched (``[B, N, 3]`` points with a ``[B, N]`` validity mask, padded, never looped per
point); the lifting is :mod:`argus.geometry`'s unprojection on its :func:`~argus.geometry.grid_subsample` grid.
"""

from __future__ import annotations

import torch
from torch import Tensor

from argus.geometry import grid_subsample, subsample_intrinsics, transform_points, unproject_depth

__all__ = ["farthest_point_sample", "lift_depth", "crop_to_box", "check_box"]


def farthest_point_sample(points: Tensor, mask: Tensor, m: int) -> Tensor:
    """Farthest point sampling in torch: indices ``[B, m]`` into ``points [B, N, 3]`` (valid ``mask [B, N]``).

    Starts from the first valid point, then repeatedly takes the valid point farthest from those taken
    (ties: the lowest index). With fewer than ``m`` valid points some repeat; only valid points are taken
    while a row has any. Rows with no valid point return index 0 (callers mask by ``mask.gather``). Invalid
    points may hold any value (inf, NaN): they never enter a distance that is kept.
    """
    B, N, _ = points.shape
    if mask.shape != (B, N) or mask.dtype != torch.bool:
        raise ValueError(f"mask must be bool [B, N] = [{B}, {N}] matching points; got {mask.dtype} {list(mask.shape)}")
    if int(m) < 1:
        raise ValueError(f"m must be >= 1 (points to sample); got {m}")
    # Valid points first (stable: their order, hence the start and the ties, are unchanged), padding cut to the
    # fullest row: the m iterations then scan only as many points as some row has valid.
    order = mask.to(torch.uint8).argsort(dim=1, descending=True, stable=True)
    n = max(int(mask.sum(1).max()), 1)
    order = order[:, :n]
    msk = mask.gather(1, order)
    pts = points.gather(1, order[..., None].expand(-1, -1, 3))
    # Invalid slots hold 0 (finite) and start at distance -1: min(-1, d >= 0) keeps them at -1, below every valid
    # point, without a mask per iteration. Coordinate-major [B, 3, n]: each iteration streams three contiguous rows.
    pts = torch.where(msk[..., None], pts, torch.zeros_like(pts)).transpose(1, 2).contiguous()
    dist = torch.where(msk, torch.full_like(pts[:, 0], torch.finfo(pts.dtype).max), torch.full_like(pts[:, 0], -1.0))
    far = torch.zeros(B, 1, dtype=torch.long, device=points.device)  # the first valid point (or 0 in an empty row)
    idx = torch.empty(B, int(m), dtype=torch.long, device=points.device)
    for i in range(int(m)):
        idx[:, i] = far[:, 0]
        q = pts.gather(2, far[:, None].expand(B, 3, 1))  # [B, 3, 1]
        torch.minimum(dist, (pts - q).square_().sum(1), out=dist)
        far = dist.argmax(dim=1, keepdim=True)
    return order.gather(1, idx)


def lift_depth(depth: Tensor, K: Tensor, T_world_cam: Tensor, stride: int) -> tuple[Tensor, Tensor]:
    """World points ``[B, V*h*w, 3]`` and validity ``[B, V*h*w]`` from ``depth [B, V, H, W]`` (metres, 0 or
    non-finite = no measurement), ``K [B, V, 3, 3]`` and ``T_world_cam [B, V, 4, 4]``, on the
    :func:`argus.geometry.grid_subsample` grid (the one ``DepthReconstruction(stride=...)`` uses)."""
    d = grid_subsample(depth, stride)
    pts = transform_points(T_world_cam, unproject_depth(d, subsample_intrinsics(K, stride)).flatten(2, 3))  # [B, V, h*w, 3]
    valid = torch.isfinite(d) & (d > 0)
    return pts.flatten(1, 2), valid.flatten(1, 3)


def check_box(box: object, name: str = "workspace") -> Tensor:
    """``[[x0, y0, z0], [x1, y1, z1]]`` (low and high corners, metres) -> float32 ``[2, 3]``; ValueError otherwise."""
    try:
        b = torch.as_tensor(box, dtype=torch.float32)
    except (TypeError, ValueError, RuntimeError):
        b = None
    if b is None or b.shape != (2, 3) or not bool(torch.isfinite(b).all()) or bool((b[0] > b[1]).any()):
        raise ValueError(f"{name} must be [[x0, y0, z0], [x1, y1, z1]] (low <= high corners, metres); got {box!r}")
    return b


def crop_to_box(points: Tensor, mask: Tensor, box: Tensor) -> Tensor:
    """``mask [..., N]`` and-ed with "inside ``box [2, 3]``" (closed: a point on a face is inside) for ``points [..., N, 3]``."""
    return mask & ((points >= box[0]) & (points <= box[1])).all(-1)
