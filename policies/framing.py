"""Framing a raw camera view on the dataset's canonical box (``preprocess.frame``, the protocol's ``framed64``).

Each raw view is cropped to the pixel bounding box of the box's 8 projected corners, grown so the box fills the
output up to ``margin`` on each side in its binding axis, with the output's aspect ratio about the box's
centre, and resampled to ``size``: the raw view then frames the workspace as tightly as the canonical camera
(:meth:`argus.CanonicalCamera.fit`: ``margin`` = free fraction of the image per side, the box's projection
centred). The window is computed per frame from that frame's ``K`` / ``T_world_cam`` (cameras differ per
episode and per sample), so a batch is framed in one ``grid_sample`` call. A window reaching past the image
reads zeros there (no stretching); a camera with a box corner behind it keeps its whole image (letterboxed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from argus.camera import _box_corners
from argus.geometry import invert_rigid, project_points, transform_points
from policies.pointcloud import check_box

__all__ = ["Frame", "make_frame"]

MAX_MARGIN = 0.45  # as CanonicalCamera.fit: a margin of 0.5 leaves no room for the box


class Frame(nn.Module):
    """The crop window of a world box in each view, and the view resampled through it.

    Args:
        box: ``[[x0, y0, z0], [x1, y1, z1]]`` world (robot base) box, metres.
        margin: free fraction of the output on each side in the binding axis, in [0, 0.45].
        size: output ``(h, w)`` pixels, each >= 8.
    """

    def __init__(self, box: Tensor, margin: float, size: tuple[int, int]) -> None:
        super().__init__()
        self.register_buffer("corners", _box_corners(box.float()), persistent=False)  # [8, 3]
        self.margin, self.size = float(margin), (int(size[0]), int(size[1]))

    def extra_repr(self) -> str:
        return f"margin={self.margin}, size={self.size}"

    def windows(self, K: Tensor, T_world_cam: Tensor, image_size: tuple[int, int]) -> Tensor:
        """``K [..., 3, 3]``, ``T_world_cam [..., 4, 4]`` of ``image_size (H, W)`` images -> windows ``[..., 4]``
        ``(x0, y0, x1, y1)`` in continuous source pixels (pixel (0, 0) covers [0, 1) x [0, 1)), of the output's
        aspect ratio, centred on the box's projected bounding box, which fills ``1 - 2 margin`` of the binding axis."""
        H, W = image_size
        h, w = self.size
        pts = transform_points(invert_rigid(T_world_cam), self.corners.to(T_world_cam.dtype))  # [..., 8, 3]
        uv, z = project_points(pts, K)
        lo, hi = uv.min(-2).values, uv.max(-2).values  # [..., 2]
        centre = (lo + hi) / 2
        # source pixels per output pixel: the binding axis puts the box at (1 - 2 margin) of the output
        scale = torch.maximum((hi[..., 0] - lo[..., 0]) / w, (hi[..., 1] - lo[..., 1]) / h) / (1 - 2 * self.margin)
        # A corner behind the camera has no projection: keep the whole image (fit inside, centred).
        whole = ~(z > 1e-6).all(-1) | ~torch.isfinite(scale) | (scale <= 0)
        scale = torch.where(whole, torch.full_like(scale, max(H / h, W / w)), scale)
        centre = torch.where(whole[..., None], centre.new_tensor([W / 2, H / 2]).expand_as(centre), centre)
        half = torch.stack([scale * w, scale * h], -1) / 2
        return torch.cat([centre - half, centre + half], -1)

    def resample(self, x: Tensor, windows: Tensor, mode: str = "bilinear") -> Tensor:
        """``x [N, C, H, W]`` through ``windows [N, 4]`` -> ``[N, C, h, w]`` (outside the image: 0). ``mode``:
        ``"bilinear"`` (images) or ``"nearest"`` (depth: each output pixel is one source value, or 0)."""
        H, W = x.shape[-2:]
        h, w = self.size
        # output pixel centres as fractions of the window, then grid_sample's [-1, 1] (align_corners=False)
        fy = (torch.arange(h, device=x.device, dtype=windows.dtype) + 0.5) / h
        fx = (torch.arange(w, device=x.device, dtype=windows.dtype) + 0.5) / w
        x0, y0, x1, y1 = windows.unbind(-1)
        gx = (x0[:, None] + fx * (x1 - x0)[:, None]) * (2 / W) - 1  # [N, w]
        gy = (y0[:, None] + fy * (y1 - y0)[:, None]) * (2 / H) - 1  # [N, h]
        grid = torch.stack([gx[:, None, :].expand(-1, h, w), gy[:, :, None].expand(-1, h, w)], -1)
        return F.grid_sample(x, grid.to(x.dtype), mode=mode, padding_mode="zeros", align_corners=False)

    def intrinsics(self, K: Tensor, windows: Tensor) -> Tensor:
        """``K [..., 3, 3]`` of the source -> the framed view's ``[..., 3, 3]`` (u' = (u - x0) w / (x1 - x0))."""
        h, w = self.size
        sx = w / (windows[..., 2] - windows[..., 0])
        sy = h / (windows[..., 3] - windows[..., 1])
        A = torch.zeros(*windows.shape[:-1], 3, 3, dtype=K.dtype, device=K.device)
        A[..., 0, 0], A[..., 1, 1], A[..., 2, 2] = sx, sy, 1.0
        A[..., 0, 2], A[..., 1, 2] = -windows[..., 0] * sx, -windows[..., 1] * sy
        return A @ K

    def forward(self, images: Tensor, K: Tensor, T_world_cam: Tensor, depth: Tensor | None = None
                ) -> tuple[Tensor, Tensor | None, Tensor]:
        """Frame ``images [B, T, V, C, H, W]`` (bilinear) and ``depth [B, T, V, H, W]`` (nearest) with one window per
        (b, t, v) from ``K [B, T, V, 3, 3]`` / ``T_world_cam [B, T, V, 4, 4]``; returns ``images [B, T, V, C, h, w]``,
        ``depth [B, T, V, h, w]`` (or None) and the windows ``[B, T, V, 4]``."""
        lead, (C, H, W) = images.shape[:3], images.shape[3:]
        win = self.windows(K, T_world_cam, (H, W))
        flat = win.reshape(-1, 4)
        out = self.resample(images.reshape(-1, C, H, W), flat).reshape(*lead, C, *self.size)
        if depth is not None:
            depth = self.resample(depth.reshape(-1, 1, H, W), flat, "nearest").reshape(*lead, *self.size)
        return out, depth, win


def make_frame(frame: Mapping[str, object] | None, name: str = "preprocess.frame") -> Frame | None:
    """``{box: [[x0, y0, z0], [x1, y1, z1]], margin: m, size: [h, w] | s}`` (a Hydra node or dict) -> a :class:`Frame`;
    None -> None; a ValueError naming ``<name>.<key>`` otherwise."""
    if frame is None:
        return None
    if not isinstance(frame, Mapping):
        raise ValueError(f"{name} must be null or {{box, margin, size}}; got {frame!r}")
    keys = {"box", "margin", "size"}
    if set(frame) != keys:
        raise ValueError(f"{name} must have exactly the keys {sorted(keys)}; got {sorted(frame)}")
    try:
        box = check_box([[float(v) for v in row] for row in frame["box"]], f"{name}.box")  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"{name}.box must be [[x0, y0, z0], [x1, y1, z1]] (low <= high corners, metres); "
                         f"got {frame['box']!r}") from None
    m = frame["margin"]
    if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 <= float(m) <= MAX_MARGIN:
        raise ValueError(f"{name}.margin must be a number in [0, {MAX_MARGIN}] (free fraction of the framed view per "
                         f"side, as the canonical camera's margin); got {m!r}")
    s = frame["size"]
    if isinstance(s, int):
        size = [s, s]
    else:
        size = list(s) if isinstance(s, Sequence) and not isinstance(s, str) else []  # a Hydra ListConfig is a Sequence
    if len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 8 for v in size):
        raise ValueError(f"{name}.size must be [h, w] (or one int) pixels, each an integer >= 8; got {s!r}")
    return Frame(box, float(m), (size[0], size[1]))
