"""An analytic tabletop: exact RGB-D from any camera by ray casting, for tests and the demo.

Geometry (metres, world = robot base frame, z up): a table top (rectangle at z = 0) with a
checkerboard, axis-aligned boxes with striped faces and a sphere with latitude bands. Colours
are view-independent (no lighting), so a canonical render can be compared with the ground truth
pixel for pixel. Everything is batched over cameras; no loops over pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import look_at, pixel_grid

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
        uv1 = F.pad(pixel_grid(H, W, dev, dt), (0, 1), value=1.0).reshape(-1, 3)  # [P, 3]
        # Rays with unit z in the camera: the hit parameter t is then the z-depth itself.
        d_cam = uv1 @ torch.linalg.inv(K).transpose(-1, -2)  # [..., P, 3]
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


def intrinsics_from_fov(fov_deg: float, image_size: tuple[int, int], dtype: torch.dtype = torch.float32) -> Tensor:
    """``[3, 3]`` pinhole K with vertical field of view ``fov_deg``, square pixels, centred."""
    H, W = image_size
    f = (H / 2) / math.tan(math.radians(fov_deg) / 2)
    return torch.tensor([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]], dtype=dtype)


def orbit_camera(
    azimuth_deg: float, elevation_deg: float, distance: float, target: tuple[float, float, float] = (0.0, 0.0, 0.05)
) -> Tensor:
    """``T_world_cam [4, 4]`` on a sphere around ``target``; azimuth 0 is the -y side (the table's
    head, facing +y), counter-clockwise seen from above."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    tgt = torch.tensor(target, dtype=torch.float64)
    eye = tgt + distance * torch.tensor([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)], dtype=torch.float64)
    return look_at(eye, tgt, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)).float()
