"""VGGT's ``absT_quaR_FoV`` pose encoding and its cameras, in torch, batched.

Conventions of VGGT, kept here (callers convert at the boundary):

- extrinsics are ``T_cam_world`` ``[..., 3, 4]`` (OpenCV axes, camera-from-world; world = first camera);
- the encoding is ``[t (3), q (4), fov_h, fov_w]`` with the quaternion **scalar-last** ``(x, y, z, w)``;
  kornia's quaternions are scalar-first ``(w, x, y, z)``, so every call into kornia reorders explicitly;
- intrinsics put the principal point at ``(W/2, H/2)`` for **integer pixel centres** (pixel (0, 0) is at
  (0, 0)); ARGUS puts pixel centres at +0.5, see :func:`vggt_to_argus_intrinsics`.
"""

from __future__ import annotations

import torch
from kornia.geometry.conversions import quaternion_to_rotation_matrix, rotation_matrix_to_quaternion
from torch import Tensor

__all__ = [
    "quat_xyzw_to_matrix",
    "matrix_to_quat_xyzw",
    "pose_encoding_to_extri_intri",
    "extri_intri_to_pose_encoding",
    "vggt_to_argus_intrinsics",
    "argus_to_vggt_intrinsics",
    "extrinsics_to_T_model_cam",
]


def quat_xyzw_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices ``[..., 3, 3]`` of (not necessarily unit) quaternions ``q [..., 4]`` in (x, y, z, w) order."""
    return quaternion_to_rotation_matrix(q[..., [3, 0, 1, 2]])  # xyzw -> kornia's wxyz


def matrix_to_quat_xyzw(R: Tensor) -> Tensor:
    """Unit quaternions ``[..., 4]`` (x, y, z, w), real part made non-negative, of rotations ``R [..., 3, 3]``."""
    q_wxyz = rotation_matrix_to_quaternion(R)
    q_wxyz = torch.where(q_wxyz[..., :1] < 0, -q_wxyz, q_wxyz)
    return q_wxyz[..., [1, 2, 3, 0]]  # kornia's wxyz -> xyzw


def pose_encoding_to_extri_intri(
    pose_encoding: Tensor, image_size_hw: tuple[int, int] | None = None, build_intrinsics: bool = True
) -> tuple[Tensor, Tensor | None]:
    """Cameras of an encoding ``[..., 9]``.

    Args:
        pose_encoding: ``[..., 9]`` = translation, quaternion (xyzw), fov_h, fov_w (radians).
        image_size_hw: ``(H, W)`` in pixels; needed for the intrinsics.
        build_intrinsics: return intrinsics too.

    Returns:
        ``extrinsics [..., 3, 4]`` (``T_cam_world``, OpenCV) and ``intrinsics [..., 3, 3]`` (VGGT's pixel
        convention, principal point ``(W/2, H/2)``) or None.
    """
    if pose_encoding.shape[-1] != 9:
        raise ValueError(f"pose_encoding must be [..., 9]; got {list(pose_encoding.shape)}")
    T = pose_encoding[..., :3]
    R = quat_xyzw_to_matrix(pose_encoding[..., 3:7])
    extrinsics = torch.cat([R, T[..., None]], dim=-1)
    if not build_intrinsics:
        return extrinsics, None
    if image_size_hw is None:
        raise ValueError("image_size_hw must be given (H, W) to build intrinsics")
    H, W = image_size_hw
    fov_h, fov_w = pose_encoding[..., 7], pose_encoding[..., 8]
    fy = (H / 2.0) / torch.tan(fov_h / 2.0)
    fx = (W / 2.0) / torch.tan(fov_w / 2.0)
    K = pose_encoding.new_zeros(*pose_encoding.shape[:-1], 3, 3)
    K[..., 0, 0] = fx
    K[..., 1, 1] = fy
    K[..., 0, 2] = W / 2
    K[..., 1, 2] = H / 2
    K[..., 2, 2] = 1.0
    return extrinsics, K


def extri_intri_to_pose_encoding(extrinsics: Tensor, intrinsics: Tensor, image_size_hw: tuple[int, int]) -> Tensor:
    """Encoding ``[..., 9]`` of ``extrinsics [..., 3 or 4, 4]`` (``T_cam_world``) and ``intrinsics [..., 3, 3]``.

    The quaternion is returned with a non-negative real part, as upstream.
    """
    if extrinsics.shape[-1] != 4 or extrinsics.shape[-2] not in (3, 4):
        raise ValueError(f"extrinsics must be [..., 3, 4] or [..., 4, 4]; got {list(extrinsics.shape)}")
    if intrinsics.shape[-2:] != (3, 3):
        raise ValueError(f"intrinsics must be [..., 3, 3]; got {list(intrinsics.shape)}")
    R, T = extrinsics[..., :3, :3], extrinsics[..., :3, 3]
    H, W = image_size_hw
    fov_h = 2 * torch.atan((H / 2) / intrinsics[..., 1, 1])
    fov_w = 2 * torch.atan((W / 2) / intrinsics[..., 0, 0])
    return torch.cat([T, matrix_to_quat_xyzw(R), fov_h[..., None], fov_w[..., None]], dim=-1).float()


def vggt_to_argus_intrinsics(K: Tensor) -> Tensor:
    """VGGT's integer-centred pixel coordinates -> ARGUS's (+0.5): shift the principal point by +0.5."""
    K = K.clone()
    K[..., 0, 2] += 0.5 * K[..., 2, 2]
    K[..., 1, 2] += 0.5 * K[..., 2, 2]
    return K


def argus_to_vggt_intrinsics(K: Tensor) -> Tensor:
    """Inverse of :func:`vggt_to_argus_intrinsics`."""
    K = K.clone()
    K[..., 0, 2] -= 0.5 * K[..., 2, 2]
    K[..., 1, 2] -= 0.5 * K[..., 2, 2]
    return K


def extrinsics_to_T_model_cam(extrinsics: Tensor) -> Tensor:
    """``T_cam_world [..., 3, 4]`` -> camera-to-model ``[..., 4, 4]`` in closed form (R^T, -R^T t)."""
    R, t = extrinsics[..., :3, :3], extrinsics[..., :3, 3:]
    Rt = R.transpose(-1, -2)
    out = torch.zeros(*extrinsics.shape[:-2], 4, 4, dtype=extrinsics.dtype, device=extrinsics.device)
    out[..., :3, :3] = Rt
    out[..., :3, 3:] = -Rt @ t
    out[..., 3, 3] = 1.0
    return out
