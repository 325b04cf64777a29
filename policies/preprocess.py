"""Observation preprocessing shared by the policy heads (``preprocess=argus|none|kyc|vista_depth``).

A preprocessor turns the raw multi-camera streams of a ``[B, T, ...]`` batch into the image views
a head encodes, ``views [B, T, N, C, h, w]`` (N views, C channels), or (``output = "points"``) into a point
cloud ``points [B, T, N, 3]`` with its ``mask [B, T, N]``:

- :class:`NonePreprocess`: the raw camera images, one view per camera (classical DP).
  The raw-camera preprocessings (none, rgbd, kyc) take ``frame={box, margin, size}``: each view cropped per frame
  to the canonical box's projection with the canonical margin and resampled (:mod:`policies.framing`).
- :class:`ArgusPreprocess`: the ARGUS canonical render, one view (C = 3, + learned features, + the mask).
- :class:`KYCPreprocess`: KYC (Jiang et al. 2025): each raw image with its per-pixel Plücker ray
  map (direction, moment; robot base frame) concatenated, C = 9.
- :class:`RGBDPreprocess` (``rgbd``): each raw image with its sensor depth as a fourth channel (C = 4), the
  depth normalised to a fixed metric range (plain DP's input, depth-matched to the rows that read depth).
- :class:`PointCloudPreprocess` (``cloud``): DP3's input (Ze et al. 2024): the sensor-depth cloud in the robot
  base frame, cropped to the workspace box and farthest-point sampled to N points; it yields points
  (``output = "points"``), not views, and the DP head encodes them with DP3's point encoder.
- :class:`VistaDepthPreprocess` (``vista_depth``): VISTA-style (Tian et al. 2024) novel-view
  augmentation for the fixed-viewpoint regime, with the novel views re-rendered from the
  simulator's sensor depth by this project's splatter (:func:`argus.render.splat`) instead of
  VISTA's ZeroNVS (not available here): an oracle-depth upper bound on VISTA's augmentation.
  Training only; at inference it is the identity.

Preprocessors are frozen (no parameters are trained) unless their layer says otherwise, and run
inside the policy so that ``select_action`` takes raw environment observations.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from torch import Tensor, nn

from argus.schema import CAMERA_PREFIX, IMAGE_PREFIX, calibration_keys, depth_key, image_key, is_calibration_key, is_depth_key
from policies.common import gather_views
from policies.framing import Frame, make_frame
from policies.pointcloud import check_box, crop_to_box, farthest_point_sample, lift_depth

PRECOMPUTED_VIEWS = "observation.images.argus_precomputed"
"""Batch key of canonical views ``[B, T, C, h, w]`` rendered once per frame before training: the layer
is frozen, so a frame's view is a pure function of the frame (runner.frames.precompute_views)."""

PRECOMPUTED_POINTS = "observation.cloud_precomputed.points"
PRECOMPUTED_MASK = "observation.cloud_precomputed.mask"
"""Batch keys of :class:`PointCloudPreprocess`'s output computed once per frame before training (``points [B, T, N, 3]``,
``mask [B, T, N]``): the cloud is parameter-free and deterministic (runner.frames.precompute_clouds)."""

__all__ = ["PRECOMPUTED_VIEWS", "PRECOMPUTED_POINTS", "PRECOMPUTED_MASK", "Preprocess", "NonePreprocess", "ArgusPreprocess", "KYCPreprocess", "VistaDepthPreprocess",
           "RGBDPreprocess", "PointCloudPreprocess"]


class Preprocess(nn.Module):
    """Base class. Subclasses set ``name``, ``requires_calibration``, ``requires_depth``."""

    name: str = "base"
    requires_calibration: bool = False
    requires_depth: bool = False
    #: what ``forward`` yields: ``"views"`` (``{"views": [B, T, N, C, h, w]}``) or ``"points"``
    #: (``{"points": [B, T, N, 3], "mask": [B, T, N]}``, robot base frame, metres)
    output: str = "views"
    #: the head uses one encoder per view (False: one view, or a shared encoder)
    separate_encoders: bool = True
    #: random-crop ratio a head uses when its config leaves it open (``crop_ratio: null``)
    default_crop_ratio: float = 0.9
    #: action representation a head uses when its config leaves it open (``action_mode: null``)
    default_action_mode: str = "absolute"

    def __init__(self, cameras: Sequence[str]) -> None:
        super().__init__()
        cameras = list(cameras)
        if not cameras or not all(isinstance(c, str) and c for c in cameras):
            raise ValueError(f"cameras must be a non-empty list of camera names (e.g. ['cam0', 'cam1']); got {cameras!r}")
        self.cameras = cameras
        self.frame: Frame | None = None  # raw-camera views framed on the canonical box (policies.framing), or as recorded

    def required_features(self) -> list[str]:
        """Dataset feature keys this preprocessing needs."""
        keys = [image_key(c) for c in self.cameras]
        if self.requires_calibration:
            keys += [k for c in self.cameras for k in calibration_keys(c)]
        if self.requires_depth:
            keys += [depth_key(c) for c in self.cameras]
        return keys

    def check_features(self, features: Mapping[str, object], dataset: str = "the dataset") -> None:
        """ValueError if ``features`` (a dataset's feature dict) lacks what this preprocessing needs."""
        missing = [k for k in self.required_features() if k not in features]
        if missing:
            what = []
            if any(is_calibration_key(k) for k in missing):
                what.append("per-frame camera calibration (camera.<cam>.K (9,), camera.<cam>.T_world_cam (16,))")
            if any(is_depth_key(k) for k in missing):
                what.append("depth (observation.depth.<cam>, metres)")
            if any(k.startswith(IMAGE_PREFIX) for k in missing):
                what.append("camera images")
            have = sorted(k for k in features if k.startswith(("observation.", CAMERA_PREFIX)))
            raise ValueError(
                f"preprocess={self.name} needs {' and '.join(what)} for cameras {self.cameras}; "
                f"{dataset} lacks {missing}. It has {have}. "
                + ("Use a dataset written by argus_bench.generate (it stores calibration and depth) or preprocess=none."
                   if self.requires_calibration or self.requires_depth else "Check dataset.cameras.")
            )

    def view_specs(self, image_size: tuple[int, int]) -> dict[str, tuple[int, int, int]]:
        """Output view names -> ``(C, h, w)`` for raw images of ``image_size``."""
        raise NotImplementedError

    def gather(self, batch: Mapping[str, Tensor], calibration: bool = False, depth: bool = False) -> dict[str, Tensor | None]:
        """:func:`policies.common.gather_views`, framed when ``frame`` is set: images (bilinear) and depth (nearest)
        through each frame's window ``window [B, T, V, 4]`` (also returned), ``K`` that of the framed view."""
        framed = self.frame is not None
        v = gather_views(batch, self.cameras, calibration=calibration or framed, depth=depth, where=f"preprocess={self.name}")
        if framed:
            v["images"], v["depth"], v["window"] = self.frame(v["images"], v["K"], v["T_world_cam"], v["depth"])
            v["K"] = self.frame.intrinsics(v["K"], v["window"])
        return v

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """``batch`` ``[B, T, ...]`` streams -> ``{"views": [B, T, N, C, h, w]}`` (plus head-specific extras)."""
        raise NotImplementedError


class NonePreprocess(Preprocess):
    """The raw camera images, one view per camera.

    Args:
        cameras: dataset camera names.
        frame: None (the views as recorded) or ``{box, margin, size}``: each view cropped to the projection of
            ``box`` (the dataset's canonical box) with the canonical camera's ``margin`` and resampled to ``size``
            (:mod:`policies.framing`; the protocol's ``framed64``). Framing reads each frame's calibration.
    """

    name = "none"
    channels = 3  # of a view

    def __init__(self, cameras: Sequence[str], frame: Mapping[str, object] | None = None) -> None:
        super().__init__(cameras)
        self.frame = make_frame(frame)
        if self.frame is not None:
            self.requires_calibration = True  # the window follows each frame's camera

    def view_specs(self, image_size: tuple[int, int]) -> dict[str, tuple[int, int, int]]:
        size = image_size if self.frame is None else self.frame.size
        return {c: (self.channels, *size) for c in self.cameras}

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        return {"views": self.gather(batch)["images"]}


def _positive_int(value: object, name: str, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1 ({what}); got {value!r}")
    return int(value)


class RGBDPreprocess(NonePreprocess):
    """Each raw camera image with its sensor depth as a fourth channel: ``views [B, T, V, 4, H, W]``.

    The depth channel is ``clamp((d - lo) / (hi - lo), 0, 1)`` for ``depth_range = (lo, hi)`` metres, fixed
    (not fitted to a dataset), so it has RGB's [0, 1] scale and means the same distance in every run; a pixel
    with no measurement (0 or non-finite) is 0, as is anything nearer than ``lo``; beyond ``hi`` is 1. The
    default (0, 2) m keeps the scene (0.4-1.5 m from the cameras of both benchmarks) in (0.2, 0.75) and
    saturates only the far background. The head's crop and warps act on all four channels together.

    Args:
        cameras: dataset camera names.
        depth_range: ``(lo, hi)`` metres mapped to [0, 1], ``0 <= lo < hi``.
        frame: as :class:`NonePreprocess`; the depth is framed with the image's window, nearest-neighbour.
    """

    name = "rgbd"
    requires_depth = True
    channels = 4

    def __init__(self, cameras: Sequence[str], depth_range: Sequence[float] = (0.0, 2.0),
                 frame: Mapping[str, object] | None = None) -> None:
        super().__init__(cameras, frame)
        try:
            lo, hi = (float(x) for x in depth_range)
        except (TypeError, ValueError):
            lo = hi = float("nan")
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
            raise ValueError(f"depth_range must be [lo, hi] metres with 0 <= lo < hi (mapped to [0, 1]); got {depth_range!r}")
        self.depth_range = (lo, hi)

    def normalize_depth(self, depth: Tensor) -> Tensor:
        """``depth [...]`` metres -> the depth channel ``[...]`` in [0, 1] (0 where there is no measurement)."""
        lo, hi = self.depth_range
        valid = torch.isfinite(depth) & (depth > 0)
        return torch.where(valid, ((depth - lo) / (hi - lo)).clamp(0.0, 1.0), torch.zeros_like(depth))

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        v = self.gather(batch, depth=True)  # framed: depth through the same window, nearest (no mixed values)
        img = v["images"]
        return {"views": torch.cat([img, self.normalize_depth(v["depth"]).to(img.dtype)[:, :, :, None]], dim=3)}


class PointCloudPreprocess(Preprocess):
    """DP3's observation (Ze et al. 2024): the sensor-depth cloud of all cameras, xyz only.

    Each frame's depth is lifted with its calibration into the robot base frame (:func:`policies.pointcloud.lift_depth`,
    every ``depth_stride``-th pixel, as 3D Diffuser Actor's scene), cropped to the ``workspace`` box (None: no crop)
    and farthest-point sampled to ``num_points`` (:func:`policies.pointcloud.farthest_point_sample`). Frames with
    fewer valid points repeat some; a frame with none gives an all-False mask (points 0). No parameters.

    Args:
        cameras: dataset camera names.
        num_points: points per frame (DP3: 512 or 1024).
        workspace: ``[[x0, y0, z0], [x1, y1, z1]]`` robot-base-frame box, metres (the dataset's ``workspace``), or None.
        depth_stride: pixel stride of the lifting (1: every pixel).
    """

    name = "cloud"
    requires_calibration = True
    requires_depth = True
    output = "points"
    separate_encoders = False  # one point encoder for the fused cloud
    default_crop_ratio = 1.0  # nothing to crop: the DP head's image crop does not apply

    def __init__(self, cameras: Sequence[str], num_points: int = 512, workspace: Sequence[Sequence[float]] | None = None,
                 depth_stride: int = 1) -> None:
        super().__init__(cameras)
        self.num_points = _positive_int(num_points, "num_points", "points sampled per frame")
        self.depth_stride = _positive_int(depth_stride, "depth_stride", "pixel stride when lifting depth")
        self.register_buffer("workspace", None if workspace is None else check_box(workspace), persistent=False)

    def view_specs(self, image_size: tuple[int, int]) -> dict[str, tuple[int, int, int]]:
        raise ValueError(f"preprocess={self.name} yields points [B, T, {self.num_points}, 3], not views; "
                         "the DP head encodes them with its point encoder (policies.dp.point_encoder)")

    def cloud(self, depth: Tensor, K: Tensor, T_world_cam: Tensor) -> tuple[Tensor, Tensor]:
        """``depth [B, V, H, W]``, ``K [B, V, 3, 3]``, ``T_world_cam [B, V, 4, 4]`` -> the sampled ``points
        [B, num_points, 3]`` (0 where invalid) and ``mask [B, num_points]``."""
        pts, valid = lift_depth(depth, K, T_world_cam, self.depth_stride)
        if self.workspace is not None:
            valid = crop_to_box(pts, valid, self.workspace.to(pts.dtype))
        idx = farthest_point_sample(pts, valid, self.num_points)
        mask = valid.gather(1, idx)
        pts = pts.gather(1, idx[..., None].expand(-1, -1, 3))
        return torch.where(mask[..., None], pts, torch.zeros_like(pts)), mask

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        if PRECOMPUTED_POINTS in batch:  # training on clouds sampled once per frame (runner.frames.precompute_clouds)
            return {"points": batch[PRECOMPUTED_POINTS], "mask": batch[PRECOMPUTED_MASK].bool()}
        v = gather_views(batch, self.cameras, calibration=True, depth=True, where=f"preprocess={self.name}")
        B, T = v["depth"].shape[:2]
        pts, mask = self.cloud(v["depth"].flatten(0, 1), v["K"].flatten(0, 1), v["T_world_cam"].flatten(0, 1))
        return {"points": pts.unflatten(0, (B, T)), "mask": mask.unflatten(0, (B, T))}


class KYCPreprocess(Preprocess):
    """Raw images with per-pixel Plücker rays (direction d, moment o x d; robot base frame), C = 9.

    Args:
        cameras: dataset camera names.
        shared_encoder: one image encoder for all cameras, as KYC's Diffusion Policy has (the rays tell the
            cameras apart); False (default, the study's rows so far): one encoder per camera, as plain DP.
        ray_scale: factor on the six ray channels (1: KYC's code, unnormalised). Under Adam every stem weight
            moves at the same rate, so the input's scale sets how fast the ray term grows beside RGB's; with
            constant rays (fixed regime) that term is a learned positional pattern ahead of the spatial softmax
            (results/diagnosis/kyc_fixed/README.md).
        frame: as :class:`NonePreprocess` (the rays are those of the framed view's pixels).
    """

    name = "kyc"
    requires_calibration = True
    default_action_mode = "relative"  # KYC's recipe: actions relative to the end effector

    def __init__(self, cameras: Sequence[str], shared_encoder: bool = False, ray_scale: float = 1.0,
                 frame: Mapping[str, object] | None = None) -> None:
        super().__init__(cameras)
        self.frame = make_frame(frame)
        if not isinstance(shared_encoder, bool):
            raise ValueError(f"shared_encoder must be true or false; got {shared_encoder!r}")
        if isinstance(ray_scale, bool) or not isinstance(ray_scale, (int, float)) or not 0 < ray_scale < float("inf"):
            raise ValueError(f"ray_scale must be a positive finite number (factor on the ray channels); got {ray_scale!r}")
        self.separate_encoders = not shared_encoder
        self.ray_scale = float(ray_scale)

    def view_specs(self, image_size: tuple[int, int]) -> dict[str, tuple[int, int, int]]:
        return {c: (9, *(image_size if self.frame is None else self.frame.size)) for c in self.cameras}

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        from argus.geometry import plucker_rays

        v = self.gather(batch, calibration=True)  # framed: K is the framed view's, so the rays follow the crop
        img = v["images"]
        rays = plucker_rays(v["K"], v["T_world_cam"], tuple(img.shape[-2:]))  # [B, T, V, 6, H, W]
        return {"views": torch.cat([img, (self.ray_scale * rays).to(img.dtype)], dim=3)}


class ArgusPreprocess(Preprocess):
    """The ARGUS canonical view: all cameras fused into one render from the canonical camera.

    The reconstruction is always frozen. The rest of the layer trains end to end with the policy
    when it has parameters: ``features=C`` adds an :class:`argus.FeatureEncoder` whose per-pixel
    features are splatted beside RGB (the view then has 3 + C channels), and a canonical camera
    built with ``learnable=True`` moves its pose and focal length (within its limits). A trainable
    layer renders online at every step (its views are not a fixed function of the frame).

    Args:
        layer: an ``argus.ARGUS`` layer (reconstruction backend + canonical camera).
        cameras: dataset camera names fed to the layer, in order.
        use_depth: pass sensor depth to the layer (default: whatever its reconstruction needs).
        append_mask: add the coverage mask as a channel.
        features: channels of a learned feature encoder splatted beside RGB (0: none).
        crop_ratio: the head's random crop of the canonical view when the head leaves it open (``crop_ratio:
            null``), in (0, 1], 1 = no crop; None: 0.9. A benchmark whose objects move less than the crop shifts
            the view needs 1 (configs/experiment/cpu_metaworld.yaml).
    """

    name = "argus"
    requires_calibration = True
    separate_encoders = False
    default_crop_ratio = 0.9  # a small shift only: the canonical camera frames the workspace with a margin for it

    def __init__(self, layer: nn.Module, cameras: Sequence[str], use_depth: bool | None = None, append_mask: bool = False,
                 features: int = 0, crop_ratio: float | None = None) -> None:
        super().__init__(cameras)
        if int(features) < 0:
            raise ValueError(f"features must be >= 0 (channels of the learned feature encoder, 0 = none); got {features}")
        if crop_ratio is not None:
            if isinstance(crop_ratio, bool) or not (isinstance(crop_ratio, (int, float)) and 0.0 < float(crop_ratio) <= 1.0):
                raise ValueError(f"crop_ratio must be in (0, 1] (crop side / view side, 1 = no crop) or None; got {crop_ratio!r}")
            self.default_crop_ratio = float(crop_ratio)
        self.layer = layer
        rec = getattr(layer, "reconstruction", None)
        self.use_depth = bool(getattr(rec, "needs_depth", False)) if use_depth is None else bool(use_depth)
        self.requires_depth = self.use_depth
        self.append_mask = bool(append_mask)
        if int(features) > 0:
            from argus.layer import FeatureEncoder

            if getattr(layer, "feature_encoder", None) is not None:
                raise ValueError("features must be 0 when the layer already has a feature_encoder; got both")
            layer.feature_encoder = FeatureEncoder(int(features))
        enc = getattr(layer, "feature_encoder", None)
        self.features = int(getattr(enc, "channels", 0)) if enc is not None else 0
        if rec is not None:
            rec.requires_grad_(False)

    @property
    def augments(self) -> bool:
        """True when training corrupts the layer's inputs per sample (:class:`policies.robust.RobustArgusPreprocess`): the
        canonical view is then no function of the frame and cannot be precomputed."""
        return False

    @property
    def trainable(self) -> bool:
        """True when the layer has parameters the policy loss trains (feature encoder, learnable camera)."""
        return any(p.requires_grad for p in self.layer.parameters())

    def train(self, mode: bool = True) -> ArgusPreprocess:
        # The reconstruction stays in eval mode whatever the policy does (it also enforces this itself).
        super().train(mode)
        rec = getattr(self.layer, "reconstruction", None)
        if rec is not None:
            rec.eval()
        return self

    def canonical_size(self) -> tuple[int, int]:
        cam = getattr(self.layer, "canonical", None)
        size = getattr(cam, "image_size", None)
        if size is None:
            raise ValueError("ArgusPreprocess: layer.canonical.image_size is needed to size the policy encoder")
        return tuple(int(s) for s in size)  # type: ignore[return-value]

    def view_specs(self, image_size: tuple[int, int]) -> dict[str, tuple[int, int, int]]:
        return {"canonical": (3 + self.features + int(self.append_mask), *self.canonical_size())}

    def view_mask(self, batch: Mapping[str, Tensor], images: Tensor, depth: Tensor | None) -> Tensor:
        """``[B, T, V]`` bool, False for a missing view (a lost camera: black image, no depth measurement,
        :func:`argus.layer.missing_views`); the batch's depth is read for it even when the layer needs none."""
        from argus.layer import missing_views

        if depth is None and all(depth_key(c) in batch for c in self.cameras):
            depth = gather_views(batch, self.cameras, calibration=False, depth=True, where=f"preprocess={self.name}")["depth"]
        return ~missing_views(images, depth)

    def run_layer(self, batch: Mapping[str, Tensor]):
        """The layer's output for every (b, t): fields ``[B*T, ...]``; also returns (B, T). Missing views (a lost
        camera) are passed to the layer as ``valid`` (:meth:`view_mask`): it renders from the others."""
        v = gather_views(batch, self.cameras, calibration=True, depth=self.use_depth, where=f"preprocess={self.name}")
        img = v["images"]
        B, T, V = img.shape[:3]
        flat = lambda x: None if x is None else x.flatten(0, 1)  # noqa: E731
        valid = self.view_mask(batch, img, v["depth"])
        with torch.set_grad_enabled(torch.is_grad_enabled() and self.trainable):
            out = self.layer(flat(img), flat(v["K"]), flat(v["T_world_cam"]), depth=flat(v["depth"]), valid=flat(valid))
        return out, B, T

    def aligned_cloud(self, images: Tensor, K: Tensor, T_world_cam: Tensor, depth: Tensor | None):
        """ARGUS's metric, world-frame cloud without the canonical render (reconstruction + alignment).

        Args: ``images [B, V, 3, H, W]``, ``K [B, V, 3, 3]``, ``T_world_cam [B, V, 4, 4]``, ``depth [B, V, H, W]``.
        Returns an :class:`argus.align.AlignedCloud` (``points [B, N, 3]``, ``mask [B, N]``, ``colors``); a
        missing view (black, no depth: :func:`argus.layer.missing_views`) contributes no points.
        """
        from argus.align import align_to_world
        from argus.layer import missing_views, validate_views

        L = self.layer
        valid = ~missing_views(images, depth)
        images, K, T_world_cam, depth = validate_views(images, K, T_world_cam, depth if self.use_depth else None)
        with torch.no_grad():
            rec = L.reconstruction(images, K, T_world_cam, depth)
            return align_to_world(rec, T_world_cam, L.align_mode, L.conf_percentile, L.conf_threshold, L.workspace,
                                  view_valid=valid)

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        if PRECOMPUTED_VIEWS in batch:  # training on views rendered once (runner.frames.precompute_views)
            return {"views": batch[PRECOMPUTED_VIEWS][:, :, None]}
        out, B, T = self.run_layer(batch)
        x = out.image if out.features is None else torch.cat([out.image, out.features], dim=1)
        if self.append_mask:
            x = torch.cat([x, out.mask.to(x.dtype)], dim=1)
        return {"views": x.reshape(B, T, 1, *x.shape[1:])}


class VistaDepthPreprocess(NonePreprocess):
    """VISTA-style novel-view augmentation (training only), from sensor depth and our splatter.

    With probability ``p`` per (sample, camera), the T observation frames of that camera are
    re-rendered, with the camera's own intrinsics, from one perturbed pose: an arc about the world
    z axis through the point the camera looks at (``+-arc_deg``), an elevation change about the
    camera's x axis (``+-elevation_deg``), and a small translation (``+-translate_m``). Actions are
    unchanged; pixels nothing projects to are black. At inference (``eval()``) it is the identity.
    A training call also returns the poses the views were rendered from (``T_world_cam [B, T, V, 4, 4]``).
    """

    name = "vista_depth"
    requires_calibration = True
    requires_depth = True

    def __init__(self, cameras: Sequence[str], p: float = 0.5, arc_deg: float = 30.0, elevation_deg: float = 10.0,
                 translate_m: float = 0.03, splat_radius: float | None = None) -> None:
        super().__init__(cameras)
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p must be a probability in [0, 1]; got {p}")
        self.p, self.arc_deg, self.elevation_deg, self.translate_m = float(p), float(arc_deg), float(elevation_deg), float(translate_m)
        self.splat_radius = splat_radius  # None: argus.render's default footprint

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        if not self.training or self.p == 0.0:
            return super().forward(batch)
        from kornia.geometry.conversions import axis_angle_to_rotation_matrix

        from argus.geometry import transform_points, unproject_depth
        from argus.render import splat

        v = gather_views(batch, self.cameras, calibration=True, depth=True, where=f"preprocess={self.name}")
        img, K, T, depth = v["images"], v["K"], v["T_world_cam"], v["depth"]
        B, Tn, V, _, H, W = img.shape
        dev, dt = img.device, img.dtype
        # One perturbation per (b, v), shared across the T frames.
        do = torch.rand(B, V, device=dev) < self.p
        if not bool(do.any()):
            return {"views": img, "T_world_cam": T}
        u = lambda: torch.rand(B * V, device=dev) * 2 - 1  # noqa: E731
        arc, elev = u() * math.radians(self.arc_deg), u() * math.radians(self.elevation_deg)
        trans = torch.stack([u(), u(), u()], -1) * self.translate_m
        # Pivot: the point on the optical axis at the median valid depth of the first frame.
        T0, d0 = T[:, 0].reshape(B * V, 4, 4), depth[:, 0].reshape(B * V, H * W)
        valid0 = torch.isfinite(d0) & (d0 > 0)
        med = torch.where(valid0, d0, torch.full_like(d0, float("nan"))).nanmedian(dim=1).values
        med = torch.nan_to_num(med, nan=1.0)
        pivot = T0[:, :3, 3] + med[:, None] * T0[:, :3, 2]
        # Arc about the world z axis, elevation about the camera's x axis (axis-angle -> R by kornia).
        R_arc = axis_angle_to_rotation_matrix(torch.tensor([0.0, 0.0, 1.0], device=dev) * arc[:, None])
        R_el = axis_angle_to_rotation_matrix(T0[:, :3, 0] * elev[:, None])
        R = R_arc @ R_el
        M = torch.eye(4, device=dev).repeat(B * V, 1, 1)  # world -> world motion
        M[:, :3, :3] = R
        M[:, :3, 3] = pivot - (R @ pivot[:, :, None])[..., 0] + trans
        M = M[:, None].expand(B * V, Tn, 4, 4).reshape(B, V, Tn, 4, 4).transpose(1, 2)  # [B, T, V, 4, 4]
        M = torch.where(do[:, None, :, None, None], M, torch.eye(4, device=dev, dtype=M.dtype))
        T_new = M @ T
        pts = transform_points(T.flatten(0, 2), unproject_depth(depth.flatten(0, 2), K.flatten(0, 2)).reshape(-1, H * W, 3))
        valid = (torch.isfinite(depth) & (depth > 0)).flatten(0, 2).reshape(-1, H * W)
        cols = img.flatten(0, 2).reshape(-1, 3, H * W).transpose(1, 2)
        sel = do[:, None, :].expand(B, Tn, V).reshape(-1)
        rendered, _, _ = splat(pts[sel], cols[sel].contiguous(), K.flatten(0, 2)[sel], T_new.flatten(0, 2)[sel],
                               (H, W), valid=valid[sel], **({} if self.splat_radius is None else {"radius": float(self.splat_radius)}))
        out = img.flatten(0, 2).clone()
        out[sel] = rendered.to(dt).clamp(0, 1)
        return {"views": out.reshape(B, Tn, V, 3, H, W), "T_world_cam": T_new}
