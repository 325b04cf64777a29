"""Unprojection of VGGT depth maps with VGGT cameras (official ``depth_to_world_coords_points``), batched."""

from __future__ import annotations

import torch
from torch import Tensor

from argus.models.vggt.pose_encoding import extrinsics_to_T_model_cam

__all__ = ["depth_to_cam_points", "unproject_depth_map_to_point_map"]


def depth_to_cam_points(depth: Tensor, intrinsics: Tensor) -> Tensor:
    """Camera-frame points ``[..., H, W, 3]`` from z-depth ``[..., H, W]`` and VGGT ``intrinsics [..., 3, 3]``.

    Pixel (row v, column u) sits at integer coordinates ``(u, v)`` (VGGT's convention) and the skew is
    ignored (zero in VGGT): ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy``.
    """
    H, W = depth.shape[-2:]
    u = torch.arange(W, device=depth.device, dtype=depth.dtype)
    v = torch.arange(H, device=depth.device, dtype=depth.dtype)
    fx, fy = intrinsics[..., 0, 0, None, None], intrinsics[..., 1, 1, None, None]
    cx, cy = intrinsics[..., 0, 2, None, None], intrinsics[..., 1, 2, None, None]
    x = (u[None, :] - cx) * depth / fx
    y = (v[:, None] - cy) * depth / fy
    return torch.stack([x, y, depth], dim=-1)


def unproject_depth_map_to_point_map(depth: Tensor, extrinsics: Tensor, intrinsics: Tensor) -> Tensor:
    """World points ``[..., H, W, 3]`` (world = VGGT's first camera) from depth and VGGT cameras.

    Args:
        depth: ``[..., H, W]`` or ``[..., H, W, 1]`` z-depth.
        extrinsics: ``[..., 3, 4]`` ``T_cam_world``.
        intrinsics: ``[..., 3, 3]`` in VGGT's pixel convention.
    """
    if depth.shape[-1] == 1 and depth.ndim == extrinsics.ndim + 1:
        depth = depth[..., 0]
    cam = depth_to_cam_points(depth, intrinsics)
    T = extrinsics_to_T_model_cam(extrinsics)
    H, W = depth.shape[-2:]
    flat = cam.reshape(*cam.shape[:-3], H * W, 3)
    world = flat @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]
    return world.reshape(cam.shape)
