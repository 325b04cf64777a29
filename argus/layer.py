"""The ARGUS layer: reconstruction (frozen) -> metric alignment -> canonical render."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.profiler import record_function

from argus.align import ALIGN_MODES, AlignedCloud, AlignMode, align_to_world
from argus.camera import CanonicalCamera
from argus.checks import check_finite, check_intrinsics, check_rigid, check_same_device, check_shape, value_checks_enabled
from argus.geometry import pixel_rays
from argus.reconstruction.base import Reconstruction
from argus.render import DEFAULT_RADIUS_PX, DEFAULT_TEMPERATURE, splat

__all__ = ["ARGUS", "ARGUSOutput", "FeatureEncoder", "validate_views", "missing_views"]


class FeatureEncoder(nn.Module):
    """A small per-view image encoder for :class:`ARGUS`'s ``feature_encoder``: ``[N, 3, H, W] -> [N, C, H, W]``.

    Three 3x3 convolutions (GroupNorm, SiLU), full resolution, so every reconstructed point gets the
    features of its own pixel; trained by the downstream loss through the renderer.
    """

    def __init__(self, channels: int, hidden: int = 32) -> None:
        super().__init__()
        if int(channels) < 1 or int(hidden) < 1:
            raise ValueError(f"channels and hidden must be >= 1; got channels={channels}, hidden={hidden}")
        groups = max(1, min(8, hidden // 4))
        self.channels = int(channels)
        self.net = nn.Sequential(
            nn.Conv2d(3, hidden, 3, padding=1), nn.GroupNorm(groups, hidden), nn.SiLU(),
            nn.Conv2d(hidden, hidden, 3, padding=1), nn.GroupNorm(groups, hidden), nn.SiLU(),
            nn.Conv2d(hidden, int(channels), 3, padding=1),
        )

    def forward(self, images: Tensor) -> Tensor:
        # channels-last: oneDNN's convolutions and GroupNorm run ~15% faster (CPU, fwd + bwd), same numbers
        return self.net((images * 2 - 1).contiguous(memory_format=torch.channels_last))


@dataclass
class ARGUSOutput:
    """What the layer returns (h x w: the canonical image size, N = V * h' * w' points).

    Attributes:
        image: ``[B, 3, h, w]`` RGB render from the canonical camera, in [0, 1].
        mask: ``[B, 1, h, w]`` alpha (coverage) in [0, 1).
        depth: ``[B, 1, h, w]`` z-depth in the canonical camera, 0 where empty.
        points: ``[B, N, 3]`` aligned cloud, world (robot base) frame, metres.
        point_mask: ``[B, N]`` bool.
        colors: ``[B, N, 3]`` the points' RGB.
        features: ``[B, C, h, w]`` rendered learned features, or None without an encoder.
        point_features: ``[B, N, C]`` the points' learned features, or None.
        cloud: the full :class:`~argus.align.AlignedCloud` (scale, transform, pair).
    """

    image: Tensor
    mask: Tensor
    depth: Tensor
    points: Tensor
    point_mask: Tensor
    colors: Tensor
    features: Tensor | None
    point_features: Tensor | None
    cloud: AlignedCloud


def validate_views(
    images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None = None
) -> tuple[Tensor, Tensor, Tensor, Tensor | None]:
    """Check and normalise a multi-view observation at the public boundary.

    Accepts float images ``[B, V, 3, H, W]`` in [0, 1] or uint8 ``[B, V, H, W, 3]`` (converted once).
    Returns the (possibly converted) tensors; raises ``ValueError`` naming the argument otherwise.
    """
    if not isinstance(images, Tensor):
        raise ValueError(f"images must be a torch.Tensor [B, V, 3, H, W]; got {type(images).__name__}")
    if images.dtype == torch.uint8:
        check_shape(images, "images", ("B", "V", "H", "W", 3), "uint8 [B, V, H, W, 3]")
        images = images.permute(0, 1, 4, 2, 3).float() / 255.0
    dims = check_shape(images, "images", ("B", "V", 3, "H", "W"), "[B, V, 3, H, W]")
    B, V, H, W = dims["B"], dims["V"], dims["H"], dims["W"]
    if not images.is_floating_point():
        raise ValueError(f"images must be float in [0, 1] or uint8; got dtype {images.dtype}")
    check_finite(images, "images")
    if value_checks_enabled():
        lo, hi = float(images.min()), float(images.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"images must be in [0, 1]; got values in [{lo:.3g}, {hi:.3g}]")
    check_shape(intrinsics, "intrinsics", (B, V, 3, 3), f"[B, V, 3, 3] with B={B}, V={V} matching images")
    check_shape(extrinsics, "extrinsics", (B, V, 4, 4), f"[B, V, 4, 4] with B={B}, V={V} matching images")
    if depth is not None:
        check_shape(depth, "depth", (B, V, H, W), f"[B, V, H, W] with B={B}, V={V}, H={H}, W={W} matching images")
    check_same_device(images=images, intrinsics=intrinsics, extrinsics=extrinsics, depth=depth)
    check_intrinsics(intrinsics, "intrinsics")
    check_rigid(extrinsics, "extrinsics")
    return images, intrinsics.to(images.dtype), extrinsics.to(images.dtype), None if depth is None else depth.to(images.dtype)


def missing_views(images: Tensor, depth: Tensor | None = None) -> Tensor:
    """``[..., V]`` bool: the views a lost camera left, an all-zero (black) image whose depth (if given) holds no
    measurement (every value 0 or non-finite), the project's convention for a missing view.

    Args: ``images [..., V, 3, H, W]`` (float or uint8), ``depth [..., V, H, W]`` metres or None.
    """
    black = ~images.flatten(-3).ne(0).any(-1)
    if depth is None:
        return black
    return black & ~(torch.isfinite(depth) & (depth > 0)).flatten(-2).any(-1)


def check_view_mask(valid: Tensor | None, B: int, V: int, device: torch.device) -> Tensor | None:
    """``valid`` must be None or a bool ``[B, V]`` (True = the view is there); returned on ``device``."""
    if valid is None:
        return None
    if not isinstance(valid, Tensor) or valid.dtype != torch.bool or tuple(valid.shape) != (B, V):
        got = f"{valid.dtype} {list(valid.shape)}" if isinstance(valid, Tensor) else type(valid).__name__
        raise ValueError(f"valid must be a bool tensor [B, V] = [{B}, {V}] (True: the view is there); got {got}")
    return valid.to(device)


class ARGUS(nn.Module):
    """Viewpoint-free observations: re-render multi-view RGB(-D) from one canonical camera.

    ``forward(images, intrinsics, extrinsics, depth=None, valid=None)`` runs

    1. ``reconstruction`` (frozen, eval, no gradients): per-view point maps in its own frame;
    2. :func:`argus.align.align_to_world`: equation 1's metric scale and the known extrinsics move
       the cloud into the robot base frame, with confidence filtering and a workspace crop;
    3. :func:`argus.render.splat`: soft z-buffer splatting from ``canonical``.

    Gradients flow to the canonical camera (if learnable) and to the optional ``feature_encoder``,
    an ``nn.Module`` mapping images ``[B*V, 3, H, W]`` to features ``[B*V, C, H', W']`` that cover
    the image; they are sampled at the reconstruction grid's pixels and splatted beside RGB
    (``out.features``; ``out.image`` stays the RGB render, 3 channels more in the same pass).

    Args:
        reconstruction: a :class:`~argus.reconstruction.Reconstruction` backend.
        canonical: the :class:`~argus.camera.CanonicalCamera` to render from.
        align_mode: ``pair`` (equation 1), ``umeyama``, ``known_poses``, ``depth_consistency`` or ``per_view_consistency``
            (:func:`argus.align.align_to_world`).
        conf_percentile, conf_threshold, workspace: filters, see :func:`align_to_world`.
        radius, radius_world, max_radius, temperature, background, background_weight: renderer settings,
            see :func:`argus.render.splat`.
        fill_gaps: grow each point's footprint to meet its neighbours in its source image (``splat``'s
            ``grid``): no holes where the canonical camera sees a surface closer or more frontally than
            the input cameras did.
        feature_encoder: optional per-view encoder trained end to end through the renderer.
    """

    def __init__(
        self,
        reconstruction: Reconstruction,
        canonical: CanonicalCamera,
        align_mode: AlignMode = "pair",
        conf_percentile: float | None = None,
        conf_threshold: float | None = None,
        workspace: Tensor | list | None = None,
        radius: float = DEFAULT_RADIUS_PX,
        radius_world: float | None = None,
        temperature: float = DEFAULT_TEMPERATURE,
        background: float | tuple[float, float, float] = 0.0,
        background_weight: float = 1e-2,
        feature_encoder: nn.Module | None = None,
        fill_gaps: bool = False,
        max_radius: float = 4.0,
    ) -> None:
        super().__init__()
        if not isinstance(reconstruction, Reconstruction):
            raise ValueError(f"reconstruction must be an argus.reconstruction.Reconstruction; got {type(reconstruction).__name__}")
        if not isinstance(canonical, CanonicalCamera):
            raise ValueError(f"canonical must be an argus.CanonicalCamera; got {type(canonical).__name__}")
        if align_mode not in ALIGN_MODES:
            raise ValueError(f"align_mode must be one of {list(ALIGN_MODES)}; got {align_mode!r}")
        self.reconstruction = reconstruction.requires_grad_(False).eval()
        self.canonical = canonical
        self.align_mode = align_mode
        self.conf_percentile = conf_percentile
        self.conf_threshold = conf_threshold
        if workspace is not None:
            workspace = torch.as_tensor(workspace, dtype=torch.float32)
            if workspace.shape != (2, 3) or bool((workspace[0] > workspace[1]).any()):
                raise ValueError(f"workspace must be [[xmin, ymin, zmin], [xmax, ymax, zmax]] with min <= max; got {workspace.tolist()}")
        self.register_buffer("workspace", workspace, persistent=False)
        self.render_kwargs = dict(radius=radius, radius_world=radius_world, max_radius=max_radius, temperature=temperature,
                                  background_weight=background_weight)
        self.fill_gaps = bool(fill_gaps)
        self.register_buffer("background", torch.as_tensor(background, dtype=torch.float32).expand(3).clone(), persistent=False)
        self.feature_encoder = feature_encoder

    def _features_on_grid(self, images: Tensor, K_in: Tensor, K_out: Tensor | None, grid: tuple[int, int]) -> Tensor:
        """Encode each view and sample its features at the reconstruction grid's pixel centres.

        The backend's grid (strided, cropped, padded or resized) relates to the input image through
        its updated intrinsics: input pixel = ``K_in K_out^-1`` output pixel, exactly.
        Returns ``[B, V, h, w, C]``.
        """
        B, V, _, H, W = images.shape
        h, w = grid
        f = self.feature_encoder(images.flatten(0, 1))  # [B*V, C, H', W'] covering the input image
        if K_out is None:
            K_out = K_in
        # Rays through the output grid's pixel centres (z = 1), re-projected with the input K.
        rays = pixel_rays(K_out.to(images.dtype), h, w).flatten(-3, -2)  # [B, V, h*w, 3]
        uv = (rays @ K_in.transpose(-1, -2))[..., :2]  # input-pixel coordinates
        g = (uv / uv.new_tensor([W, H]) * 2 - 1).view(B * V, h, w, 2)  # align_corners=False convention
        f = F.grid_sample(f, g.to(f.dtype), mode="bilinear", padding_mode="border", align_corners=False)
        return f.unflatten(0, (B, V)).permute(0, 1, 3, 4, 2)

    def forward(self, images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None = None,
                valid: Tensor | None = None) -> ARGUSOutput:
        """
        Args:
            images: ``[B, V, 3, H, W]`` in [0, 1] (or uint8 ``[B, V, H, W, 3]``).
            intrinsics: ``[B, V, 3, 3]`` for the image size.
            extrinsics: ``[B, V, 4, 4]`` ``T_world_cam`` (robot base frame, OpenCV axes).
            depth: ``[B, V, H, W]`` metres, for backends that need it.
            valid: ``[B, V]`` bool, False for a view that is missing (a lost camera: :func:`missing_views`); None:
                all there. The render comes from the views that remain: a missing view contributes no points and
                the alignment's scale pair is chosen among the others (:func:`argus.align.align_to_world`; a row
                with fewer than 2 keeps :data:`argus.align.FALLBACK_SCALE`, a row with none renders empty).
        """
        # record_function labels let benchmarks/render.py attribute time to each stage.
        with record_function("argus.validate"):
            images, intrinsics, extrinsics, depth = validate_views(images, intrinsics, extrinsics, depth)
            if self.reconstruction.needs_depth and depth is None:
                raise ValueError(f"depth must be given for {type(self.reconstruction).__name__} ([B, V, H, W] metres); got None")
            valid = check_view_mask(valid, images.shape[0], images.shape[1], images.device)
        with record_function("argus.reconstruct"):
            rec = self.reconstruction(images, intrinsics, extrinsics, depth)
        if self.feature_encoder is not None:
            with record_function("argus.encode"):
                rec.features = self._features_on_grid(images, intrinsics, rec.intrinsics, rec.points.shape[2:4])
        with record_function("argus.align"):
            cloud = align_to_world(rec, extrinsics, self.align_mode, self.conf_percentile, self.conf_threshold, self.workspace,
                                   view_valid=valid)
        return self.render(cloud)

    def render(self, cloud: AlignedCloud) -> ARGUSOutput:
        """Splat an aligned cloud (:func:`argus.align.align_to_world`) from the canonical camera."""
        with record_function("argus.render"):
            B = cloud.points.shape[0]
            K, T = self.canonical.batch(B)
            feats = cloud.colors if cloud.features is None else torch.cat([cloud.colors, cloud.features], dim=-1)
            bg = self.background if cloud.features is None else F.pad(self.background, (0, cloud.features.shape[-1]))
            rendered, alpha, zbuf = splat(
                cloud.points, feats.to(cloud.points.dtype), K.to(cloud.points), T.to(cloud.points), self.canonical.image_size,
                valid=cloud.mask, background=bg, orthographic=self.canonical.orthographic,
                grid=cloud.grid if self.fill_gaps else None, **self.render_kwargs,
            )
        return ARGUSOutput(
            image=rendered[:, :3], mask=alpha, depth=zbuf, points=cloud.points, point_mask=cloud.mask,
            colors=cloud.colors, features=rendered[:, 3:] if cloud.features is not None else None,
            point_features=cloud.features, cloud=cloud,
        )
