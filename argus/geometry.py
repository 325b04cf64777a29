"""Camera geometry in the project's conventions (OpenCV cameras, ``T_world_cam``, metres).

All functions are batched over arbitrary leading dimensions and differentiable. Pixel centres
are at integer + 0.5 (pixel (0, 0) covers [0, 1) x [0, 1)).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from kornia.geometry.conversions import axis_angle_to_rotation_matrix
from kornia.geometry.linalg import inverse_transformation
from kornia.geometry import create_meshgrid
from torch import Tensor

__all__ = [
    "pixel_grid",
    "rotation_angle_deg",
    "pixel_rays",
    "intrinsics_from_fov",
    "transform_points",
    "invert_rigid",
    "camera_centers",
    "largest_baseline_pair",
    "make_pose",
    "look_at",
    "spherical_direction",
    "project_points",
    "unproject_depth",
    "pose_from_axis_angle",
    "umeyama",
    "plucker_rays",
    "scale_intrinsics",
    "grid_subsample",
    "subsample_intrinsics",
]


def pixel_grid(h: int, w: int, device: torch.device | None = None, dtype: torch.dtype = torch.float32) -> Tensor:
    """Pixel-centre coordinates ``[H, W, 2]`` as (u, v) = (col + 0.5, row + 0.5)."""
    return create_meshgrid(h, w, normalized_coordinates=False, device=device, dtype=dtype)[0] + 0.5


def pixel_rays(K: Tensor, h: int, w: int) -> Tensor:
    """Camera-frame rays ``[..., H, W, 3]`` through the pixel centres, scaled to z = 1 (skew included)."""
    uv1 = F.pad(pixel_grid(h, w, K.device, K.dtype), (0, 1), value=1.0)  # [H, W, 3]
    return uv1 @ torch.linalg.inv(K)[..., None, :, :].transpose(-1, -2)


def intrinsics_from_fov(fov_deg: float, image_size: tuple[int, int], dtype: torch.dtype = torch.float32) -> Tensor:
    """``[3, 3]`` pinhole K with vertical field of view ``fov_deg``, square pixels, centred principal point."""
    h, w = image_size
    f = (h / 2) / math.tan(math.radians(fov_deg) / 2)
    return torch.tensor([[f, 0.0, w / 2], [0.0, f, h / 2], [0.0, 0.0, 1.0]], dtype=dtype)


def transform_points(T: Tensor, points: Tensor) -> Tensor:
    """Apply ``T [..., 4, 4]`` to ``points [..., N, 3]`` (leading dims broadcast)."""
    return points @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]


def invert_rigid(T: Tensor) -> Tensor:
    """Inverse of rigid ``T [..., 4, 4]`` in closed form (R^T, -R^T t)."""
    lead = T.shape[:-2]
    return inverse_transformation(T.reshape(-1, 4, 4)).reshape(*lead, 4, 4)


def camera_centers(T_world_cam: Tensor) -> Tensor:
    """Camera centres ``[..., 3]`` in the world: the translation of ``T_world_cam``."""
    return T_world_cam[..., :3, 3]


def largest_baseline_pair(T_world_cam: Tensor, valid: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """Indices ``a, b [B]`` of the two cameras farthest apart, and that distance ``[B]``.

    Args:
        T_world_cam: ``[B, V, 4, 4]``, V >= 2.
        valid: ``[B, V]`` bool, the views to choose among (None: all). A row with one valid view gets the pair
            ``(a, a)`` at distance 0, a row with none ``(0, 0)`` at distance 0.
    """
    c = camera_centers(T_world_cam)
    B, V, _ = c.shape
    d = torch.cdist(c.double(), c.double())
    if valid is not None:
        both = valid[:, :, None] & valid[:, None, :]
        d = torch.where(both, d, torch.full_like(d, -1.0))
    d = d.view(B, V * V)
    best = d.argmax(-1)
    return torch.stack([best // V, best % V], dim=-1), d.gather(-1, best[:, None])[:, 0].clamp(min=0).to(c.dtype)


def make_pose(R: Tensor, t: Tensor) -> Tensor:
    """Stack ``R [..., 3, 3]`` and ``t [..., 3]`` into ``[..., 4, 4]``."""
    T = torch.zeros(*R.shape[:-2], 4, 4, dtype=R.dtype, device=R.device)
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def look_at(eye: Tensor, target: Tensor, up: Tensor) -> Tensor:
    """OpenCV ``T_world_cam [..., 4, 4]`` of a camera at ``eye [..., 3]`` looking at ``target``.

    z (forward) points at the target, x (right) = forward x up, y (down) = z x x.
    """
    z = F.normalize(target - eye, dim=-1)
    x = torch.linalg.cross(z, up.expand_as(z), dim=-1)
    if bool((x.norm(dim=-1) < 1e-8).any()):
        raise ValueError("up must not be parallel to the viewing direction (target - eye)")
    x = F.normalize(x, dim=-1)
    y = torch.linalg.cross(z, x, dim=-1)
    return make_pose(torch.stack([x, y, z], dim=-1), eye)


def spherical_direction(azimuth_deg: Tensor | float, elevation_deg: Tensor | float) -> Tensor:
    """Unit vector ``[..., 3]`` (world frame) for azimuth / elevation in degrees, broadcast together.

    The project's one spherical convention (cameras, regions, the canonical camera's ``direction``):
    in the world = robot base frame (z up), azimuth is measured counter-clockwise seen from above
    from the +x axis (0 -> +x, 90 -> +y), elevation up from the xy-plane (90 -> +z):
    ``(cos el cos az, cos el sin az, sin el)``. Python numbers become float64; a camera at
    ``target + distance * spherical_direction(az, el)`` looks back along ``-direction``.
    """
    az, el = (x if isinstance(x, Tensor) else torch.as_tensor(x, dtype=torch.float64) for x in (azimuth_deg, elevation_deg))
    if not (az.is_floating_point() and el.is_floating_point()) or not bool(torch.isfinite(az).all() & torch.isfinite(el).all()):
        raise ValueError(f"azimuth_deg and elevation_deg must be finite floating-point degrees; got {azimuth_deg!r}, {elevation_deg!r}")
    az, el = torch.deg2rad(az), torch.deg2rad(el)
    return torch.stack(torch.broadcast_tensors(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()), dim=-1)


def project_points(points_cam: Tensor, K: Tensor, orthographic: bool = False, eps: float = 1e-8) -> tuple[Tensor, Tensor]:
    """Project camera-frame ``points_cam [..., N, 3]`` with ``K [..., 3, 3]``.

    Returns pixel coordinates ``uv [..., N, 2]`` and z-depth ``[..., N]``. Orthographic cameras
    use ``fx, fy`` as pixels per metre: u = fx x + cx. Points at z <= eps get uv from a clamped z;
    callers mask them by depth.
    """
    z = points_cam[..., 2]
    xy = points_cam[..., :2] if orthographic else points_cam[..., :2] / z.clamp(min=eps)[..., None]
    f = torch.stack([K[..., 0, 0], K[..., 1, 1]], dim=-1)[..., None, :]
    c = K[..., None, :2, 2]
    skew = K[..., 0, 1][..., None]
    u = f[..., 0] * xy[..., 0] + skew * xy[..., 1] + c[..., 0]
    v = f[..., 1] * xy[..., 1] + c[..., 1]
    return torch.stack([u, v], dim=-1), z


def unproject_depth(depth: Tensor, K: Tensor) -> Tensor:
    """Camera-frame points ``[..., H, W, 3]`` from z-depth ``[..., H, W]`` and ``K [..., 3, 3]``.

    Uses pixel centres (col + 0.5, row + 0.5) and the full inverse of K (skew included).
    """
    return pixel_rays(K.to(depth.dtype), *depth.shape[-2:]) * depth[..., None]


def pose_from_axis_angle(axis_angle: Tensor, t: Tensor) -> Tensor:
    """``[..., 4, 4]`` from axis-angle ``[..., 3]`` (radians) and translation ``[..., 3]``."""
    lead = axis_angle.shape[:-1]
    R = axis_angle_to_rotation_matrix(axis_angle.reshape(-1, 3)).reshape(*lead, 3, 3)
    return make_pose(R, t)


def umeyama(src: Tensor, dst: Tensor, weights: Tensor | None = None, with_scale: bool = True) -> tuple[Tensor, Tensor, Tensor]:
    """Least-squares similarity ``dst ~ s R src + t`` (Umeyama 1991), batched.

    Args:
        src, dst: ``[B, N, D]`` corresponding points (D = 3, or 2 for image points), N >= D not all
            on one line (plane) for a unique R.
        weights: optional ``[B, N]`` non-negative weights.
    Returns:
        ``s [B]``, ``R [B, D, D]`` (det +1), ``t [B, D]``.
    """
    w = torch.ones_like(src[..., 0]) if weights is None else weights
    w = w / w.sum(-1, keepdim=True).clamp(min=1e-12)
    mu_s = (w[..., None] * src).sum(-2)
    mu_d = (w[..., None] * dst).sum(-2)
    xs, xd = src - mu_s[..., None, :], dst - mu_d[..., None, :]
    cov = (w[..., None] * xd).transpose(-1, -2) @ xs  # [B, D, D] = sum w d s^T
    U, S, Vh = torch.linalg.svd(cov)
    d = torch.sign(torch.linalg.det(U @ Vh))
    d = torch.where(d == 0, torch.ones_like(d), d)
    D = torch.diag_embed(torch.cat([torch.ones_like(S[..., :-1]), d[..., None]], -1))  # no reflection
    R = U @ D @ Vh
    if with_scale:
        var_s = (w * xs.pow(2).sum(-1)).sum(-1)
        s = (S * torch.diagonal(D, dim1=-2, dim2=-1)).sum(-1) / var_s.clamp(min=1e-12)
    else:
        s = torch.ones_like(d)
    t = mu_d - s[..., None] * (R @ mu_s[..., None])[..., 0]
    return s, R, t


def plucker_rays(K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int]) -> Tensor:
    """Per-pixel Plücker rays ``[..., 6, H, W]`` in the world frame: unit direction d and moment o x d.

    ``K [..., 3, 3]`` and ``T_world_cam [..., 4, 4]`` share leading dims.
    """
    h, w = image_size
    d = F.normalize(pixel_rays(K, h, w) @ T_world_cam[..., None, :3, :3].transpose(-1, -2), dim=-1)
    o = T_world_cam[..., None, None, :3, 3].expand_as(d)
    m = torch.linalg.cross(o, d, dim=-1)
    return torch.cat([d, m], dim=-1).movedim(-1, -3)


def scale_intrinsics(K: Tensor, sx: float, sy: float) -> Tensor:
    """Intrinsics of an image resized by (sx, sy): pixel-centre convention keeps c' = s c."""
    S = torch.diag(torch.tensor([sx, sy, 1.0], dtype=K.dtype, device=K.device))
    return S @ K


def grid_subsample(x: Tensor, stride: int, channels_last: bool = False) -> Tensor:
    """Every ``stride``-th pixel of ``x [..., H, W]`` (or ``[..., H, W, C]``), at rows/cols ``stride * j + (stride - 1) // 2``.

    The one pixel grid of the project's strided clouds: :func:`subsample_intrinsics` gives its exact K.
    """
    o = (int(stride) - 1) // 2
    return x[..., o::stride, o::stride, :] if channels_last else x[..., o::stride, o::stride]


def subsample_intrinsics(K: Tensor, stride: int) -> Tensor:
    """``K [..., 3, 3]`` of the :func:`grid_subsample` grid: old centre ``stride*j + o + 0.5`` -> new centre ``j + 0.5``."""
    st = int(stride)
    o = (st - 1) // 2
    c = 0.5 - (o + 0.5) / st
    S = torch.tensor([[1 / st, 0, c], [0, 1 / st, c], [0, 0, 1]], dtype=K.dtype, device=K.device)
    return S @ K


def rotation_angle_deg(R: Tensor) -> Tensor:
    """Angle (degrees) of rotation matrices ``R [..., 3, 3]`` -> ``[...]``: ``arccos((tr R - 1) / 2)``.

    The error between two rotations A and B is ``rotation_angle_deg(A.mT @ B)``.
    """
    return torch.rad2deg(torch.arccos(((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)))
