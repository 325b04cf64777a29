"""Differentiable soft z-buffer point splatting.

``splat`` = :func:`~argus.render.rasterize.rasterize_points` (which pixels each point touches)
followed by :func:`~argus.render.composite.soft_zbuffer` (how touching points blend).
"""

from __future__ import annotations

import torch
from torch import Tensor

from argus.checks import check_finite, check_image_size, check_intrinsics, check_rigid, check_same_device, check_shape
from argus.render.composite import soft_zbuffer
from argus.render.rasterize import Fragments, grid_footprint, hard_zbuffer, project_to_camera, rasterize_points

__all__ = ["splat", "Fragments", "grid_footprint", "rasterize_points", "soft_zbuffer", "hard_zbuffer", "project_to_camera"]

#: Default footprint radius in pixels. A cloud with one point per pixel (any sub-pixel offset)
#: has a point within 0.5 px of every pixel centre along each axis, so 0.75 px leaves no holes;
#: a larger radius blurs texture (measured on the analytic tabletop: 22.8 dB at 0.75, 20.6 at 1.0).
DEFAULT_RADIUS_PX = 0.75
#: Default depth softness in metres: a surface 5 cm behind the visible one weighs e^-5.
DEFAULT_TEMPERATURE = 0.01


def splat(
    points: Tensor,
    features: Tensor,
    K: Tensor,
    T_world_cam: Tensor,
    image_size: tuple[int, int],
    valid: Tensor | None = None,
    radius: float = DEFAULT_RADIUS_PX,
    radius_world: float | None = None,
    max_radius: float = 4.0,
    temperature: float = DEFAULT_TEMPERATURE,
    background: Tensor | float = 0.0,
    background_weight: float = 1e-2,
    orthographic: bool = False,
    grid: tuple[int, int, int] | None = None,
) -> tuple[Tensor, Tensor, Tensor]:
    """Render a point cloud with features from a camera, differentiably.

    Args:
        points: ``[B, N, 3]`` world-frame positions.
        features: ``[B, N, C]`` per-point features (RGB or learned).
        K: ``[B, 3, 3]`` (or ``[3, 3]``) intrinsics for ``image_size``; for ``orthographic``,
            ``fx, fy`` are pixels per metre.
        T_world_cam: ``[B, 4, 4]`` (or ``[4, 4]``) camera-to-world pose, OpenCV axes.
        image_size: ``(H, W)``.
        valid: optional ``[B, N]`` bool mask, or float weights in [0, 1] that scale each point's
            footprint (coverage and blend); points with weight 0 are ignored.
        radius: footprint radius in pixels (used when ``radius_world`` is None).
        radius_world: footprint radius in metres; its pixel size follows each point's depth,
            clamped to ``[0.5, max_radius]`` pixels to bound memory.
        temperature: soft-occlusion depth scale in metres.
        background: scalar or ``[C]`` feature where nothing is drawn.
        background_weight: weight of the background in the blend.
        orthographic: projection model.
        grid: ``(V, h, w)`` when the points were unprojected from ``V`` images of ``h x w`` (in order,
            ``N = V h w``): each footprint then also grows, up to ``max_radius``, to meet its same-surface
            neighbours in its source image (:func:`~argus.render.rasterize.grid_footprint`), so surfaces the
            sources saw magnified or foreshortened render without a lattice of holes.
    Returns:
        features ``[B, C, H, W]``, alpha ``[B, 1, H, W]`` in [0, 1), depth ``[B, 1, H, W]`` (0 = empty).
    """
    H, W = check_image_size(image_size)
    dims = check_shape(points, "points", ("B", "N", 3), "[B, N, 3]")
    B, N = dims["B"], dims["N"]
    check_shape(features, "features", (B, N, None), f"[B, N, C] with B={B}, N={N}")
    if K.ndim == 2:
        K = K.expand(B, 3, 3)
    if T_world_cam.ndim == 2:
        T_world_cam = T_world_cam.expand(B, 4, 4)
    check_shape(K, "K", (B, 3, 3), f"[B, 3, 3] with B={B}")
    check_shape(T_world_cam, "T_world_cam", (B, 4, 4), f"[B, 4, 4] with B={B}")
    if valid is None:
        valid = torch.ones(B, N, dtype=torch.bool, device=points.device)
    check_shape(valid, "valid", (B, N), f"[B, N] with B={B}, N={N}")
    check_same_device(points=points, features=features, K=K, T_world_cam=T_world_cam, valid=valid)
    check_intrinsics(K, "K")
    check_rigid(T_world_cam, "T_world_cam")
    check_finite(features, "features")
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0 (metres); got {temperature}")
    if not background_weight > 0:
        raise ValueError(f"background_weight must be > 0; got {background_weight}")
    # Non-finite positions are treated as missing points, not errors: reconstructions produce them.
    point_weight = None
    if valid.is_floating_point():
        check_finite(valid, "valid")
        if bool((valid < 0).any()) or bool((valid > 1).any()):
            raise ValueError(f"valid weights must be in [0, 1]; got values in [{float(valid.min()):.3g}, {float(valid.max()):.3g}]")
        point_weight = valid
    valid = (valid > 0) & torch.isfinite(points).all(-1)
    points = torch.where(valid[..., None], points, torch.zeros_like(points))

    uv, z = project_to_camera(points, K, T_world_cam, orthographic)
    if radius_world is not None:
        f = K[:, 0, 0, None]
        r = radius_world * f if orthographic else radius_world * f / z.clamp(min=1e-6)
        r = r.clamp(0.5, max_radius)  # differentiable in z: the footprint shrinks with distance
    else:
        if not 0 < radius <= max_radius:
            raise ValueError(f"radius must be in (0, {max_radius}] pixels; got {radius}")
        r = radius
    if grid is not None:
        r = torch.maximum(grid_footprint(uv, points, valid, grid), torch.as_tensor(r, dtype=uv.dtype, device=uv.device))
        r = r.clamp(max=max_radius)
    frags = rasterize_points(uv, z, valid, (H, W), r)
    if point_weight is not None:
        frags.weight = frags.weight * point_weight.reshape(-1)[frags.point].to(frags.weight)
    return soft_zbuffer(frags, features.reshape(B * N, features.shape[-1]), temperature, background, background_weight)
