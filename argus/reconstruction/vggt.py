"""The VGGT backend: frozen VGGT turns V RGB views into point maps in its own frame and scale.

VGGT's conventions are converted here, where its output enters ARGUS:

- its extrinsics are ``T_cam_model`` 3x4 (model frame = its first input camera); ``T_model_cam`` is their
  closed-form inverse, 4x4, OpenCV axes;
- its pixel coordinates are integer-centred; ``pred_intrinsics`` are shifted by +0.5 to ARGUS's convention;
- the known input intrinsics are carried through the crop / pad / resize of the preprocessing.

The calibration given to :meth:`reconstruct` is not used by a plain VGGT (it predicts its own cameras);
alignment (:mod:`argus.align`) uses it afterwards, exactly as for the emulated-VGGT
:class:`~argus.reconstruction.DepthReconstruction`. A calibration-conditioned VGGT
(``calibration_adapter``, :mod:`argus.models.vggt.calibration`) is given the known cameras relative to the
first one, translations divided by the largest baseline b; it predicts depth in units of b, which b turns
into metres, and the known cameras place it: the output's model frame is the first camera's, in metres, so
equation 1's scale is 1 by construction.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any, Literal

import torch
from torch import Tensor

from argus.align import MIN_BASELINE
from argus.checks import check_shape
from argus.geometry import invert_rigid
from argus.models.vggt import (
    DEFAULT_REPO_ID,
    VGGT,
    VGGTConfig,
    argus_to_vggt_intrinsics,
    extrinsics_to_T_model_cam,
    pose_encoding_to_extri_intri,
    preprocess_images,
    resolve_weights,
    unproject_depth_map_to_point_map,
    vggt_to_argus_intrinsics,
)
from argus.models.vggt.calibration import known_cameras_in_baseline_units
from argus.models.vggt.loading import EXPORT_META
from argus.reconstruction.base import Reconstruction, ReconstructionOutput

__all__ = ["VGGTReconstruction"]

logger = logging.getLogger(__name__)


PointsFrom = Literal["depth", "point_head"]


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a weights file; a Hugging Face cache blob is named by it already (read, not recomputed)."""
    import hashlib
    import re

    real = Path(path).resolve()
    if real.parent.name == "blobs" and re.fullmatch(r"[0-9a-f]{64}", real.name):
        return real.name
    h = hashlib.sha256()
    with open(real, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 23), b""):
            h.update(chunk)
    return h.hexdigest()


def _as_config(config: VGGTConfig | dict | str | os.PathLike | None) -> VGGTConfig:
    if config is None:
        return VGGTConfig()
    if isinstance(config, VGGTConfig):
        return config
    if isinstance(config, dict):
        return VGGTConfig.from_dict(config)
    if hasattr(config, "items"):  # an omegaconf DictConfig from Hydra
        from omegaconf import OmegaConf

        return VGGTConfig.from_dict(OmegaConf.to_container(config, resolve=True))  # type: ignore[arg-type]
    return VGGTConfig.from_json(Path(config))


class VGGTReconstruction(Reconstruction):
    """Frozen VGGT as a reconstruction backend.

    Args:
        weights: a local ``.pt`` / ``.safetensors`` checkpoint, a directory written by
            ``python -m training.vggt.train`` (``config.json`` + ``model.safetensors``), or a hub id
            (default ``facebook/VGGT-1B``);
            None builds the model with random weights (for tests and timing only; logged).
        config: the architecture (:class:`~argus.models.vggt.VGGTConfig`, dict, or ``config.json`` path);
            default the 1B model.
        points_from: ``"depth"`` (default; the depth head unprojected with the predicted cameras, which the
            official README finds usually more accurate) or ``"point_head"`` (the point map head).
            Only the camera head and the head needed here are kept and run.
        mode: preprocessing, ``"crop"`` (official default) or ``"pad"``.
        image_width: target width (crop) / side (pad), a multiple of 14; below 518 trades accuracy for speed.
            Default 518, or the width a directory from ``training.vggt.train`` was trained at.
        conf_threshold: if set, ``valid`` also requires confidence >= this (VGGT confidences are >= 1).
        autocast: aggregator autocast: ``"auto"`` (bf16 on CUDA, fp16 below compute capability 8, off on CPU),
            a dtype, or False.
        frames_chunk_size: views per DPT chunk (bounds memory for many views).
        compile: ``torch.compile`` the aggregator (in place, state-dict keys unchanged).
        model: an already built :class:`~argus.models.vggt.VGGT` to use instead of loading ``weights``.
        cache_dir, local_files_only: passed to the hub download.
    """

    def __init__(
        self,
        weights: str | os.PathLike | None = DEFAULT_REPO_ID,
        config: VGGTConfig | dict | str | os.PathLike | None = None,
        points_from: PointsFrom = "depth",
        mode: Literal["crop", "pad"] = "crop",
        image_width: int | None = None,
        conf_threshold: float | None = None,
        autocast: Any = "auto",
        frames_chunk_size: int | None = 8,
        compile: bool = False,
        model: VGGT | None = None,
        cache_dir: str | os.PathLike | None = None,
        local_files_only: bool = False,
    ) -> None:
        super().__init__()
        if weights is not None and Path(os.fspath(weights)).expanduser().is_dir():
            # a directory written by training.vggt.train: config.json + model.safetensors + its input size
            d = Path(os.fspath(weights)).expanduser()
            for f in ("config.json", "model.safetensors"):
                if not (d / f).is_file():
                    raise FileNotFoundError(f"VGGT weights directory {d} lacks {f} (expected the output of "
                                            "python -m training.vggt.train: config.json, model.safetensors)")
            config = d / "config.json" if config is None else config
            meta = d / EXPORT_META
            if image_width is None and meta.is_file():
                stored = json.loads(meta.read_text()).get("image_width")
                if not isinstance(stored, int) or stored <= 0:
                    raise ValueError(f"{meta} must give the model's input width (image_width, a positive int); got {stored!r}")
                image_width = stored
            weights = d / "model.safetensors"
        image_width = 518 if image_width is None else image_width
        if points_from not in ("depth", "point_head"):
            raise ValueError(f"points_from must be 'depth' or 'point_head'; got {points_from!r}")
        if mode not in ("crop", "pad"):
            raise ValueError(f"mode must be 'crop' or 'pad'; got {mode!r}")
        self.points_from = points_from
        self.mode = mode
        self.conf_threshold = None if conf_threshold is None else float(conf_threshold)
        self.autocast = autocast
        self.frames_chunk_size = frames_chunk_size
        head = "depth" if points_from == "depth" else "point"
        self.heads = ("camera", head)
        if model is not None:
            if not isinstance(model, VGGT):
                raise ValueError(f"model must be an argus.models.vggt.VGGT; got {type(model).__name__}")
            missing = [h for h in self.heads if h not in model.heads]
            if missing:
                raise ValueError(f"model lacks the heads {missing} needed for points_from={points_from!r}")
            self.model = model.keep_heads(self.heads)
        elif weights is None:
            logger.warning("VGGTReconstruction: no weights given; the model has RANDOM weights (tests/timing only)")
            self.model = VGGT(_as_config(config), enable_point=head == "point", enable_depth=head == "depth")
        else:
            self.model = VGGT.from_pretrained(
                weights, _as_config(config), heads=self.heads, cache_dir=cache_dir, local_files_only=local_files_only
            )
        self._weights = None if model is not None or weights is None else os.fspath(weights)
        self._weights_file = None if self._weights is None else resolve_weights(weights, cache_dir, local_files_only=True)
        self._weights_sha256: str | None = None
        self.patch_size = self.model.config.patch_size
        if int(image_width) <= 0 or int(image_width) % self.patch_size:
            raise ValueError(
                f"image_width must be a positive multiple of the patch size {self.patch_size}; got {image_width}"
            )
        self.image_width = int(image_width)
        self.model.requires_grad_(False).eval()
        if compile:
            self.model.aggregator.compile()

    def identity(self) -> dict[str, Any]:
        """Class, weights (path or hub id) and the weights file's SHA-256 (for hub files: the blob name
        the cache stores it under, no hashing)."""
        if self._weights_file is not None and self._weights_sha256 is None:
            self._weights_sha256 = file_sha256(self._weights_file)
        return {**super().identity(), "weights": self._weights, "sha256": self._weights_sha256}

    @property
    def reloadable(self) -> bool:
        return self._weights is not None

    def reconstruct(
        self, images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None
    ) -> ReconstructionOutput:
        """Point maps on VGGT's ``h x w`` grid (see :class:`~argus.reconstruction.ReconstructionOutput`).

        Args:
            images: ``[B, V, 3, H, W]`` in [0, 1].
            intrinsics: ``[B, V, 3, 3]`` known calibration for H x W (carried to the output grid).
            extrinsics: ``[B, V, 4, 4]`` known ``T_world_cam``: ignored by a plain VGGT, required by a
                calibration-conditioned one.
            depth: ignored.
        """
        dims = check_shape(images, "images", ("B", "V", 3, "H", "W"), "[B, V, 3, H, W]")
        check_shape(
            intrinsics, "intrinsics", (dims["B"], dims["V"], 3, 3), f"[B, V, 3, 3] with B={dims['B']}, V={dims['V']}"
        )
        pre = preprocess_images(images.float(), intrinsics.float(), self.mode, self.image_width, self.patch_size)
        h, w = pre.images.shape[-2:]
        known = None
        if self.calibrated:
            if extrinsics is None:
                raise ValueError("extrinsics: a calibration-conditioned VGGT needs the known T_world_cam [B, V, 4, 4]; got None")
            check_shape(extrinsics, "extrinsics", (dims["B"], dims["V"], 4, 4), f"[B, V, 4, 4] with B={dims['B']}, V={dims['V']}")
            T_first_cam = invert_rigid(extrinsics[:, :1].float()) @ extrinsics.float()  # metres, first camera's frame
            T_cam_first, b = known_cameras_in_baseline_units(invert_rigid(extrinsics.float()))  # b [B] metres
            if bool((b < MIN_BASELINE).any()):
                raise ValueError("extrinsics: the cameras coincide; a calibration-conditioned VGGT needs a baseline")
            known = (T_cam_first, argus_to_vggt_intrinsics(pre.intrinsics))
        out = self.model(
            pre.images,
            heads=self.heads,
            autocast=self.autocast,
            frames_chunk_size=self.frames_chunk_size,
            check_inputs=False,
            **({} if known is None else {"extrinsics": known[0], "intrinsics": known[1]}),
        )
        extr, K_vggt = pose_encoding_to_extri_intri(out["pose_enc"], (h, w))
        T_model_cam = extrinsics_to_T_model_cam(extr)
        pred_K = K_vggt
        if known is not None:  # depth in baseline units -> metres, placed by the known cameras
            out = {**out, **{k: out[k] * b[:, None, None, None, None] for k in ("depth", "world_points") if k in out}}
            extr, K_vggt, T_model_cam = invert_rigid(T_first_cam)[..., :3, :4], known[1], T_first_cam
        if self.points_from == "depth":
            z = out["depth"][..., 0]
            conf = out["depth_conf"]
            points = unproject_depth_map_to_point_map(z, extr, K_vggt)
        else:
            points = out["world_points"]
            conf = out["world_points_conf"]
            B, V = points.shape[:2]
            cam = points.reshape(B, V, h * w, 3) @ extr[..., :3, :3].transpose(-1, -2) + extr[..., None, :3, 3]
            z = cam[..., 2].reshape(B, V, h, w)
        valid = pre.mask & torch.isfinite(points).all(-1) & torch.isfinite(z) & (z > 0)
        if self.conf_threshold is not None:
            valid &= conf >= self.conf_threshold
        return ReconstructionOutput(
            points=points,
            confidence=conf,
            colors=pre.images.permute(0, 1, 3, 4, 2),
            T_model_cam=T_model_cam,
            valid=valid,
            depth=z,
            intrinsics=pre.intrinsics,
            pred_intrinsics=vggt_to_argus_intrinsics(pred_K),
            metric_world=False,
        )

    @property
    def calibrated(self) -> bool:
        """Whether the model is calibration-conditioned (it is then given the known cameras)."""
        return bool(self.model.config.calibration_adapter)

    def extra_repr(self) -> str:
        return (
            f"points_from={self.points_from!r}, mode={self.mode!r}, image_width={self.image_width}, heads={self.heads}"
        )
