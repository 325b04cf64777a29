"""Point rasterizer: projects points and expands each into the pixels of its footprint.

Kept apart from the compositor (as in pytorch3d): the rasterizer only answers "which point
touches which pixel, how strongly, at what depth"; :mod:`argus.render.composite` blends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import invert_rigid, project_points, transform_points

__all__ = ["Fragments", "project_to_camera", "grid_footprint", "rasterize_points", "hard_zbuffer"]


@dataclass
class Fragments:
    """Point-pixel pairs of one rasterization, flat over the batch (M fragments).

    Attributes:
        pixel: ``[M]`` int64 index into the flattened ``B * H * W`` image grid.
        point: ``[M]`` int64 index into the flattened ``B * N`` points.
        weight: ``[M]`` footprint weight in (0, 1], differentiable in the point's position.
        z: ``[M]`` the point's depth along the optical axis.
        shape: ``(B, H, W)``.
    """

    pixel: Tensor
    point: Tensor
    weight: Tensor
    z: Tensor
    shape: tuple[int, int, int]


def project_to_camera(points: Tensor, K: Tensor, T_world_cam: Tensor, orthographic: bool = False) -> tuple[Tensor, Tensor]:
    """World ``points [B, N, 3]`` to pixels ``uv [B, N, 2]`` and depth ``z [B, N]``."""
    return project_points(transform_points(invert_rigid(T_world_cam), points), K, orthographic=orthographic)


def grid_footprint(uv: Tensor, points: Tensor, valid: Tensor, grid: tuple[int, int, int], scale: float = 0.6,
                   edge_ratio: float = 4.0) -> Tensor:
    """The footprint radius that closes the gaps between a point and its source-image neighbours.

    Points unprojected from ``V`` images of ``h x w`` pixels (``N = V h w``, row-major per view) sample each
    surface once per source pixel. Seen from another camera, a surface the source saw at a grazing angle or
    from farther away is magnified: its samples land more than a pixel apart and a fixed footprint leaves a
    lattice of holes. Each point's radius here is ``scale`` times the largest target-image distance
    (L-inf, pixels) to its eight grid neighbours on the same surface, so neighbouring footprints meet:
    with ``scale`` = 0.6, even the pixel midway between four neighbours gets alpha > 0.5 from the kernel's
    tails, and the footprints overlap no more than that (more blurs the texture where nothing was missing).
    A neighbour counts as the same surface when its 3D distance is at most ``edge_ratio`` times that of
    the point's nearest valid neighbour: a surface foreshortened up to ``acos(1 / edge_ratio)`` (75 degrees)
    stays one surface, while a depth edge (a jump of several sample spacings) does not grow the
    foreground's footprint over the background. Points without such a neighbour get 0.

    Args:
        uv: ``[B, N, 2]`` target-image pixel coordinates of the points.
        points: ``[B, N, 3]`` their 3D positions (any frame).
        valid: ``[B, N]`` bool; invalid points neither get nor lend a footprint.
        grid: ``(V, h, w)`` with ``V * h * w == N``.
        scale: radius per unit of neighbour spacing.
        edge_ratio: same-surface threshold, > 1.
    Returns:
        ``[B, N]`` radii in pixels (differentiable in ``uv``).
    """
    B, N, _ = uv.shape
    V, h, w = (int(g) for g in grid)
    if V * h * w != N:
        raise ValueError(f"grid must be (V, h, w) with V * h * w = N = {N}; got {tuple(grid)}")
    if not edge_ratio > 1:
        raise ValueError(f"edge_ratio must be > 1; got {edge_ratio}")
    g = lambda x: x.reshape(B * V, h, w, -1)  # noqa: E731
    uv_g, p_g, ok_g = g(uv), g(points.detach()), g(valid.to(uv.dtype))
    # The 8-neighbourhood as four pair offsets (right, down, down-right, down-left), each pair lending to both of
    # its points. The diagonals matter: in a lattice the target sees rotated or sheared, the widest gap is the
    # cell's centre, half a diagonal from its corners, farther (in L-inf) than half an axis step.
    per_point: list[tuple[Tensor, Tensor, Tensor]] = []  # (spacing, 3D distance, pair valid), [B*V, h, w] each
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(None), slice(0, h - dy), slice(max(0, -dx), w - max(0, dx)))
        b = (slice(None), slice(dy, h), slice(max(0, dx), w - max(0, -dx)))
        q = ((uv_g[b] - uv_g[a]).abs().amax(-1), (p_g[b] - p_g[a]).norm(dim=-1), ok_g[b][..., 0] * ok_g[a][..., 0])
        for pad in ((max(0, -dx), max(0, dx), 0, dy), (max(0, dx), max(0, -dx), dy, 0)):  # at a's places, at b's
            per_point.append(tuple(F.pad(x, pad) for x in q))
    spacing, dist, ok = (torch.stack(x, -1) for x in zip(*per_point))  # [B*V, h, w, 8]
    ok = ok > 0
    dist = torch.where(ok, dist, float("inf"))
    same = ok & (dist <= edge_ratio * dist.amin(-1, keepdim=True))
    spacing = torch.where(same, spacing, torch.zeros_like(spacing)).amax(-1)
    return (scale * spacing).reshape(B, N)


def rasterize_points(
    uv: Tensor,
    z: Tensor,
    valid: Tensor,
    image_size: tuple[int, int],
    radius: Tensor | float,
    near: float = 1e-3,
) -> Fragments:
    """Expand projected points into footprint fragments.

    Each point covers the pixels whose centres lie within ``radius`` pixels of it along both axes,
    weighted by the separable, compact, C1-smooth kernel ``w = k(du) k(dv)`` with
    ``k(x) = (1 - x^2 / r^2)^2`` on ``|x| < r``: zero with zero slope at the rim, so gradients with
    respect to the position stay continuous as pixels enter and leave a footprint, and separable
    so the per-tap work is one product. Memory is linear in N times the footprint
    (``(floor(2 r_max) + 1)^2`` taps per point, those with zero weight dropped).

    Args:
        uv: ``[B, N, 2]`` pixel coordinates (pixel centres at integer + 0.5).
        z: ``[B, N]`` depth; points with ``z <= near`` are dropped.
        valid: ``[B, N]`` bool.
        image_size: ``(H, W)``.
        radius: footprint radius in pixels, a float or ``[B, N]`` per point.
        near: near clipping depth.
    """
    B, N = z.shape
    H, W = image_size
    per_point = isinstance(radius, Tensor)
    if per_point:
        radius = radius.expand(B, N)
    rr = radius[..., None] if per_point else float(radius)
    # Cull before expanding: behind the camera, outside the image by more than the footprint.
    size = uv.new_tensor([W, H])
    keep = valid & (z > near) & ((uv > -rr) & (uv < size + rr)).all(-1)
    flat = keep.view(-1).nonzero().squeeze(1)  # index into B * N
    b = flat // N
    uvz = torch.cat([uv, z[..., None]], -1).view(-1, 3)[flat]  # one gather for u, v, z
    u, v, zk = uvz.unbind(-1)
    if per_point:
        r = radius.reshape(-1)[flat]
        r_max = float(r.detach().max()) if r.numel() else 0.0  # over surviving points only
    else:
        r, r_max = torch.full_like(u, rr), rr
    taps = int(math.floor(2 * r_max)) + 1
    offs = torch.arange(taps, device=uv.device)
    inv_r2 = r.square().reciprocal()[:, None]
    r0 = r.detach()[:, None] + 0.5

    def axis(c: Tensor, size: int) -> tuple[Tensor, Tensor]:
        # Leftmost pixel whose centre can be within r: ceil(c - r - 0.5); then T taps from there.
        c = c[:, None]
        p = torch.ceil(c.detach() - r0) + offs  # [M0, T], float (exact for image-sized integers)
        k = (1 - (p + 0.5 - c).square() * inv_r2).clamp(min=0).square()
        return p.long(), torch.where((p >= 0) & (p < size), k, 0.0)

    px, ku = axis(u, W)
    py, kv = axis(v, H)
    w = (kv[:, :, None] * ku[:, None, :]).view(-1)  # [M0 * T * T]
    pix = ((b * H)[:, None] + py).mul_(W)[:, :, None] + px[:, None, :]
    sel = (w > 0).nonzero().squeeze(1)
    src = sel // (taps * taps)
    return Fragments(pixel=pix.view(-1)[sel], point=flat[src], weight=w[sel], z=zk[src], shape=(B, H, W))


def hard_zbuffer(
    points: Tensor, K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int], valid: Tensor | None = None, orthographic: bool = False
) -> Tensor:
    """Reference hard z-buffer: each point writes its depth to the one pixel it falls in; the
    nearest wins (scatter-min). Returns depth ``[B, 1, H, W]``, 0 where empty. Not differentiable
    in position; used as the speed baseline and for visibility checks."""
    B, N, _ = points.shape
    H, W = image_size
    uv, z = project_to_camera(points, K, T_world_cam, orthographic)
    ix, iy = uv[..., 0].floor().long(), uv[..., 1].floor().long()
    ok = (z > 1e-3) & (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
    if valid is not None:
        ok &= valid
    b = torch.arange(B, device=points.device)[:, None].expand(B, N)
    idx = ((b * H + iy.clamp(0, H - 1)) * W + ix.clamp(0, W - 1))[ok]
    buf = torch.full((B * H * W,), float("inf"), dtype=points.dtype, device=points.device)
    buf.scatter_reduce_(0, idx, z[ok], reduce="amin")
    return torch.where(torch.isinf(buf), 0.0, buf).view(B, 1, H, W)
