"""An analytic tabletop: exact RGB-D from any camera by ray casting, for tests and the demo.

Geometry (metres, world = robot base frame, z up): a table top (rectangle at z = 0) with a
checkerboard, axis-aligned boxes with striped faces, a sphere with latitude bands, and a tiled
floor 0.75 m below so that every downward ray hits something. Colours
are view-independent (no lighting), so a canonical render can be compared with the ground truth
pixel for pixel. Everything is batched over cameras; no loops over pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import (
    intrinsics_from_fov, invert_rigid, look_at, pixel_rays, project_points, scale_intrinsics, spherical_direction,
    transform_points, unproject_depth,
)

__all__ = ["Box", "Sphere", "TabletopScene", "orbit_camera", "intrinsics_from_fov"]


@dataclass
class Box:
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    color: tuple[float, float, float]


@dataclass
class Sphere:
    center: tuple[float, float, float]
    radius: float
    color: tuple[float, float, float]


def _default_boxes() -> list[Box]:
    return [
        Box((0.10, 0.05, 0.05), (0.05, 0.05, 0.05), (0.85, 0.20, 0.15)),
        Box((-0.15, -0.10, 0.08), (0.04, 0.06, 0.08), (0.15, 0.45, 0.85)),
        Box((-0.05, 0.20, 0.03), (0.10, 0.04, 0.03), (0.95, 0.80, 0.20)),
    ]


def _default_spheres() -> list[Sphere]:
    return [Sphere((0.22, -0.15, 0.06), 0.06, (0.20, 0.75, 0.35))]


@dataclass
class TabletopScene:
    """The scene; ``render`` ray-casts it. Defaults give a 1.0 x 0.7 m table with four objects."""

    table_half: tuple[float, float] = (0.5, 0.35)
    checker: float = 0.05
    floor_z: float | None = -0.75  # an infinite floor under the table (None: empty background)
    boxes: list[Box] = field(default_factory=_default_boxes)
    spheres: list[Sphere] = field(default_factory=_default_spheres)

    def render(self, K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int]) -> tuple[Tensor, Tensor]:
        """Exact RGB and z-depth.

        Args:
            K: ``[..., 3, 3]``; T_world_cam: ``[..., 4, 4]`` (same leading dims).
            image_size: ``(H, W)``.
        Returns:
            rgb ``[..., 3, H, W]`` in [0, 1] (0 where nothing is hit), depth ``[..., H, W]``
            (z along the optical axis, 0 where nothing is hit).
        """
        H, W = image_size
        dt, dev = K.dtype, K.device
        # Rays with unit z in the camera: the hit parameter t is then the z-depth itself.
        d_cam = pixel_rays(K, H, W).flatten(-3, -2)  # [..., P, 3]
        d = d_cam @ T_world_cam[..., :3, :3].transpose(-1, -2)
        o = T_world_cam[..., None, :3, 3].expand_as(d)
        inf = torch.tensor(float("inf"), dtype=dt, device=dev)

        ts, cols = [], []
        # Table top z = 0 seen from above.
        t = torch.where(d[..., 2] < 0, -o[..., 2] / d[..., 2], inf)
        p = o + t[..., None] * d
        inside = (p[..., 0].abs() <= self.table_half[0]) & (p[..., 1].abs() <= self.table_half[1])
        ts.append(torch.where(inside & (t > 0), t, inf))
        parity = (torch.floor(p[..., 0] / self.checker) + torch.floor(p[..., 1] / self.checker)).remainder(2)
        light, dark = torch.tensor([0.80, 0.72, 0.60], dtype=dt, device=dev), torch.tensor([0.45, 0.33, 0.25], dtype=dt, device=dev)
        cols.append(torch.where(parity[..., None] > 0.5, light, dark))

        if self.floor_z is not None:
            t = torch.where(d[..., 2] < 0, (self.floor_z - o[..., 2]) / d[..., 2], inf)
            ts.append(torch.where(t > 0, t, inf))
            p = o + t[..., None] * d
            tiles = (torch.floor(p[..., 0] / 0.25) + torch.floor(p[..., 1] / 0.25)).remainder(2)
            cols.append(torch.where(tiles[..., None] > 0.5, torch.tensor([0.55, 0.58, 0.62], dtype=dt, device=dev), torch.tensor([0.35, 0.38, 0.45], dtype=dt, device=dev)))

        for box in self.boxes:
            c = torch.tensor(box.center, dtype=dt, device=dev)
            hsz = torch.tensor(box.half, dtype=dt, device=dev)
            inv = 1.0 / torch.where(d.abs() < 1e-12, torch.full_like(d, 1e-12), d)
            t0, t1 = (c - hsz - o) * inv, (c + hsz - o) * inv
            tn, tf = torch.minimum(t0, t1).amax(-1), torch.maximum(t0, t1).amin(-1)
            ts.append(torch.where((tn <= tf) & (tn > 0), tn, inf))
            q = (o + tn[..., None] * d - c) / hsz  # in [-1, 1]^3 on the surface
            face = q.abs().argmax(-1)  # which slab was hit: 0 x, 1 y, 2 z
            shade = torch.tensor([0.75, 0.9, 1.0], dtype=dt, device=dev)[face]
            # Stripes across each face, in the coordinate after the face's axis.
            s = torch.gather(q, -1, ((face + 1) % 3)[..., None])[..., 0]
            stripe = 0.75 + 0.25 * (torch.floor((s + 1) * 3).remainder(2))
            cols.append(torch.tensor(box.color, dtype=dt, device=dev) * (shade * stripe)[..., None])

        for sph in self.spheres:
            c = torch.tensor(sph.center, dtype=dt, device=dev)
            oc = o - c
            a = (d * d).sum(-1)
            b = (oc * d).sum(-1)
            disc = b * b - a * ((oc * oc).sum(-1) - sph.radius**2)
            t = (-b - disc.clamp(min=0).sqrt()) / a
            ts.append(torch.where((disc >= 0) & (t > 0), t, inf))
            n = (o + t[..., None] * d - c) / sph.radius
            band = 0.7 + 0.3 * torch.floor((n[..., 2].clamp(-1, 1).asin() / math.pi + 0.5) * 6).remainder(2)
            cols.append(torch.tensor(sph.color, dtype=dt, device=dev) * band[..., None])

        t_all = torch.stack(ts)  # [O, ..., P]
        t_min, idx = t_all.min(0)
        col = torch.gather(torch.stack(cols), 0, idx[None, ..., None].expand(1, *idx.shape, 3))[0]
        hit = torch.isfinite(t_min)
        depth = torch.where(hit, t_min, torch.zeros_like(t_min))
        rgb = torch.where(hit[..., None], col, torch.zeros_like(col))
        lead = K.shape[:-2]
        return rgb.transpose(-1, -2).reshape(*lead, 3, H, W), depth.reshape(*lead, H, W)


def orbit_camera(
    azimuth_deg: float, elevation_deg: float, distance: float, target: tuple[float, float, float] = (0.0, 0.0, 0.05)
) -> Tensor:
    """``T_world_cam [4, 4]`` looking at ``target`` from ``distance`` m, world z up.

    Azimuth / elevation (degrees) as everywhere in the project (:func:`argus.geometry.spherical_direction`):
    azimuth 0 on the +x side, counter-clockwise seen from above (-90 is the -y side), elevation up
    from the xy-plane.
    """
    tgt = torch.tensor(target, dtype=torch.float64)
    eye = tgt + distance * spherical_direction(float(azimuth_deg), float(elevation_deg))
    return look_at(eye, tgt, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)).float()


def canonical_ground_truth(
    scene: TabletopScene,
    K: Tensor,
    T_world_cam: Tensor,
    image_size: tuple[int, int],
    view_K: Tensor,
    view_T: Tensor,
    view_depth: Tensor,
    supersample: int = 4,
    tol: float = 0.01,
) -> tuple[Tensor, Tensor]:
    """The exact canonical view and the pixels an ideal reconstruction from the views can cover.

    Args:
        K, T_world_cam: ``[3, 3]``, ``[4, 4]`` canonical camera (for ``image_size``).
        view_K, view_T, view_depth: ``[V, 3, 3]``, ``[V, 4, 4]``, ``[V, H, W]`` the input views.
        supersample: rays per pixel side; the colour is their box-filtered mean.
        tol: relative depth tolerance of the visibility test.
    Returns:
        rgb ``[3, h, w]`` and ``observable [h, w]`` bool: every sub-sample of the pixel hits the
        scene at a surface point that at least one input view sees (not occluded there).
    """
    h, w = image_size
    s = supersample
    Ks = scale_intrinsics(K, s, s)
    rgb, depth = scene.render(Ks, T_world_cam, (h * s, w * s))
    P = transform_points(T_world_cam, unproject_depth(depth, Ks).reshape(-1, 3))  # [P, 3]
    uv, z = project_points(transform_points(invert_rigid(view_T), P.expand(view_T.shape[0], -1, -1)), view_K)  # [V, P, *]
    H, W = view_depth.shape[-2:]
    iu, iv = uv[..., 0].floor().long(), uv[..., 1].floor().long()
    inside = (iu >= 0) & (iu < W) & (iv >= 0) & (iv < H) & (z > 0)
    d = torch.gather(view_depth.reshape(view_depth.shape[0], -1), 1, (iv.clamp(0, H - 1) * W + iu.clamp(0, W - 1)))
    seen = (inside & ((d - z).abs() < tol * z)).any(0).view(h * s, w * s) & (depth > 0)
    observable = F.avg_pool2d(seen.float()[None, None], s)[0, 0] == 1
    return F.avg_pool2d(rgb[None], s)[0], observable


def psnr_coverage(image: Tensor, mask: Tensor, gt_rgb: Tensor, observable: Tensor, threshold: float = 0.5) -> tuple[float, float]:
    """PSNR (dB) on observable pixels the render covers (alpha > threshold), and the covered
    fraction of observable pixels. ``image [3, h, w]``, ``mask [1, h, w]``."""
    covered = (mask[0] > threshold) & observable
    mse = (image - gt_rgb).square().mean(0)[covered].mean()
    return float(-10 * torch.log10(mse)), float(covered.sum() / observable.sum().clamp(min=1))
