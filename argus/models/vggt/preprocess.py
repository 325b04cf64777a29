"""VGGT input preprocessing in torch (official ``load_and_preprocess_images``), with intrinsics kept in step.

``crop`` (official default): resize to width ``target_size`` keeping the aspect ratio, height rounded to a
multiple of the patch size, then centre-crop the height to at most ``target_size``.
``pad``: resize the longer side to ``target_size`` (the other rounded to a multiple of the patch size)
and pad to ``target_size x target_size`` with white, as upstream.

Resizing is bicubic with antialias (upstream: PIL bicubic on 8-bit images) and clamped to [0, 1].
Intrinsics are in ARGUS's convention (pixel centres at +0.5), for which a resize by (sx, sy) maps
``c -> s c`` and a crop / pad by an offset shifts ``c`` by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from argus.checks import check_shape, value_checks_enabled

__all__ = ["PreprocessResult", "preprocess_images", "preprocessed_size", "check_unit_range"]


@dataclass
class PreprocessResult:
    """Output of :func:`preprocess_images`.

    Attributes:
        images: ``[B, V, 3, h, w]`` in [0, 1], h and w multiples of the patch size.
        intrinsics: ``[B, V, 3, 3]`` the input intrinsics for the h x w grid, or None.
        mask: ``[B, V, h, w]`` bool, False on padding.
        scale: ``(sx, sy)`` of the resize.
        offset: ``(ox, oy)`` pixels added to x / y after the resize (negative for a crop).
    """

    images: Tensor
    intrinsics: Tensor | None
    mask: Tensor
    scale: tuple[float, float]
    offset: tuple[int, int]


def check_unit_range(images: Tensor, name: str = "images", tol: float = 1e-6) -> None:
    """Raise ``ValueError`` unless ``images`` is a floating tensor with all values in [0, 1]."""
    if not images.is_floating_point():
        raise ValueError(f"{name} must be a floating tensor in [0, 1]; got dtype {images.dtype}")
    if images.numel() == 0 or not value_checks_enabled():
        return
    lo, hi = float(images.min()), float(images.max())
    if not (lo >= -tol and hi <= 1 + tol):  # also catches NaN
        raise ValueError(f"{name} must be in [0, 1]; got values in [{lo:.4g}, {hi:.4g}]")


def preprocessed_size(
    H: int, W: int, mode: str = "crop", target_size: int = 518, patch_size: int = 14
) -> tuple[int, int, int, int]:
    """``(new_h, new_w, out_h, out_w)``: the resize and the final size for an ``H x W`` input."""
    if mode not in ("crop", "pad"):
        raise ValueError(f"mode must be 'crop' or 'pad'; got {mode!r}")
    if target_size <= 0 or target_size % patch_size:
        raise ValueError(f"target_size must be a positive multiple of the patch size {patch_size}; got {target_size}")
    if mode == "pad" and H > W:
        new_h = target_size
        new_w = round(W * (new_h / H) / patch_size) * patch_size
    else:
        new_w = target_size
        new_h = round(H * (new_w / W) / patch_size) * patch_size
    if new_h < patch_size or new_w < patch_size:
        raise ValueError(
            f"images of {H}x{W} become {new_h}x{new_w} at target_size {target_size}: a side is smaller than "
            f"the patch size {patch_size}; use a larger target_size or a less elongated image"
        )
    if mode == "crop":
        return new_h, new_w, min(new_h, target_size), new_w
    return new_h, new_w, target_size, target_size


def preprocess_images(
    images: Tensor,
    intrinsics: Tensor | None = None,
    mode: str = "crop",
    target_size: int = 518,
    patch_size: int = 14,
) -> PreprocessResult:
    """Resize / crop / pad ``images [B, V, 3, H, W]`` (in [0, 1]) for VGGT and update ``intrinsics [B, V, 3, 3]``."""
    sizes = check_shape(images, "images", ("B", "V", 3, "H", "W"), "[B, V, 3, H, W]")
    check_unit_range(images)
    if intrinsics is not None:
        check_shape(
            intrinsics,
            "intrinsics",
            (sizes["B"], sizes["V"], 3, 3),
            f"[B, V, 3, 3] with B={sizes['B']}, V={sizes['V']}",
        )
    B, V, _, H, W = images.shape
    new_h, new_w, out_h, out_w = preprocessed_size(H, W, mode, target_size, patch_size)
    x = images.reshape(B * V, 3, H, W)
    if (new_h, new_w) != (H, W):
        x = F.interpolate(x, size=(new_h, new_w), mode="bicubic", align_corners=False, antialias=True).clamp(0.0, 1.0)
    mask = torch.ones(B * V, new_h, new_w, dtype=torch.bool, device=images.device)
    ox = oy = 0
    if mode == "crop" and new_h > out_h:
        oy = -((new_h - out_h) // 2)
        x = x[:, :, -oy : -oy + out_h]
        mask = mask[:, -oy : -oy + out_h]
    if mode == "pad" and (out_h > new_h or out_w > new_w):
        top, left = (out_h - new_h) // 2, (out_w - new_w) // 2
        pad = (left, out_w - new_w - left, top, out_h - new_h - top)
        x = F.pad(x, pad, mode="constant", value=1.0)
        mask = F.pad(mask, pad, mode="constant", value=False)
        ox, oy = left, top
    if x.shape[-2] % patch_size or x.shape[-1] % patch_size:
        raise ValueError(
            f"preprocessed images must have sides divisible by the patch size {patch_size}; "
            f"got {x.shape[-2]}x{x.shape[-1]}"
        )
    sx, sy = new_w / W, new_h / H
    K = None
    if intrinsics is not None:
        S = intrinsics.new_tensor([[sx, 0.0, ox], [0.0, sy, oy], [0.0, 0.0, 1.0]])
        K = S @ intrinsics
    return PreprocessResult(
        images=x.reshape(B, V, 3, out_h, out_w),
        intrinsics=K,
        mask=mask.reshape(B, V, out_h, out_w),
        scale=(sx, sy),
        offset=(ox, oy),
    )
