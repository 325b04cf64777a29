"""VGGT's training losses, re-implemented from their definitions (facebookresearch/vggt, training/loss.py).

Shapes: ``B`` samples of ``S`` frames, ``H x W`` pixels. Every ground truth is first expressed in the
first camera's frame and divided by the mean distance of the valid points of all frames from it
(:func:`normalize_ground_truth`), the frame and scale VGGT predicts in.

- camera: L1 on the ``absT_quaR_FoV`` encoding at every refinement iteration ``i`` of ``n``, weighted
  ``gamma^(n-1-i)`` (gamma 0.6) and divided by ``n``; translation (error clamped at 100), rotation
  (quaternion) and field of view weighted 1, 1, 0.5; samples whose first frame has <= 100 valid
  pixels are left out.
- depth (and the point map, off by default): the confidence-weighted residual ``|r| c - alpha log c``
  (alpha 0.2, c >= 1 from the head's ``expp1``) plus the plain residual ``|r|``, over the valid pixels of
  all frames (zero below 100), each per-pixel array cut at its 0.98 quantile (``valid_range``) when it
  holds more than 1000 values; plus the gradient-matching term on the masked residual at strides
  1, 2, 4, 8 (no confidence), averaged over the strides.
- total = 5 camera + 1 depth (+ point), configurable.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from argus.models.vggt.calibration import known_cameras_in_baseline_units
from argus.models.vggt.pose_encoding import extri_intri_to_pose_encoding

__all__ = ["VGGTLoss", "camera_loss", "gradient_loss_multi_scale", "normalize_ground_truth", "regression_loss"]


POINT_COUNT_EPS = 1e-3  # added to the valid-point count of the mean point distance (an empty sample stays finite)


def _mean_point_distance(pts: Tensor, valid: Tensor, eps: float) -> Tensor:
    """``[B]``: the mean distance from the origin of the valid points ``pts [B, S, H, W, 3]`` over all frames."""
    m = valid.to(pts.dtype)
    return (pts.norm(dim=-1) * m).sum((1, 2, 3)) / (m.sum((1, 2, 3)) + eps)


def normalize_ground_truth(
    T_cam_world: Tensor, depth: Tensor, K: Tensor, valid: Tensor, eps: float = POINT_COUNT_EPS,
    scale_by: str = "points"
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Ground truth in the frame and scale VGGT predicts in.

    Args:
        T_cam_world: ``[B, S, 4, 4]`` world-to-camera (any world frame).
        depth: ``[B, S, H, W]`` z-depth (0 or invalid where ``valid`` is False); K: ``[B, S, 3, 3]``
            (VGGT's pixel convention: integer pixel centres); valid: ``[B, S, H, W]`` bool.

    Returns:
        ``extrinsics [B, S, 3, 4]`` camera-from-first-camera with translations scaled, ``depth [B, S, H, W]``
        and ``points [B, S, H, W, 3]`` (in the first camera's frame) scaled, and the scale ``[B]`` (the mean
        distance of the valid points from the first camera over all frames, clamped to [1e-6, 1e6]; with
        ``scale_by="baseline"``, the largest distance between two camera centres: the unit a calibration-conditioned
        VGGT is given its cameras in, :class:`~argus.reconstruction.VGGTReconstruction`).
    """
    if scale_by not in ("points", "baseline"):
        raise ValueError(f"scale_by must be 'points' or 'baseline'; got {scale_by!r}")
    B, S, H, W = depth.shape
    rel = T_cam_world @ torch.linalg.inv(T_cam_world[:, :1])  # camera <- first camera
    v, u = torch.meshgrid(torch.arange(H, device=depth.device, dtype=depth.dtype),
                          torch.arange(W, device=depth.device, dtype=depth.dtype), indexing="ij")
    pix = torch.stack([u, v, torch.ones_like(u)], -1)  # [H, W, 3], integer centres (VGGT's convention)
    rays = pix.reshape(1, 1, H * W, 3) @ torch.linalg.inv(K).transpose(-1, -2)  # [B, S, HW, 3]
    cam = rays * depth.reshape(B, S, H * W, 1)
    first_from_cam = torch.linalg.inv(rel)
    pts = cam @ first_from_cam[..., :3, :3].transpose(-1, -2) + first_from_cam[..., None, :3, 3]
    pts = pts.reshape(B, S, H, W, 3)
    if scale_by == "points":
        scale = _mean_point_distance(pts, valid, eps).clamp(1e-6, 1e6)
    else:
        scale = known_cameras_in_baseline_units(T_cam_world)[1].clamp(1e-6, 1e6)  # the unit it is given its cameras in
    extr = rel[..., :3, :].clone()
    extr[..., :3, 3] = extr[..., :3, 3] / scale[:, None, None]
    return extr, depth / scale[:, None, None, None], pts / scale[:, None, None, None, None], scale


def camera_loss(
    pose_enc_list: list[Tensor], gt_extrinsics: Tensor, gt_K: Tensor, image_hw: tuple[int, int], valid_samples: Tensor,
    gamma: float = 0.6, weights: tuple[float, float, float] = (1.0, 1.0, 0.5), clamp_translation: float = 100.0,
) -> dict[str, Tensor]:
    """L1 camera loss over the refinement iterations (``pose_enc_list``: n x ``[B, S, 9]``).

    ``gt_extrinsics [B, S, 3, 4]`` / ``gt_K [B, S, 3, 3]`` normalised (:func:`normalize_ground_truth`);
    ``valid_samples [B]`` bool. Returns ``loss_camera`` and its parts ``loss_T``, ``loss_R``, ``loss_FL``.
    """
    gt = extri_intri_to_pose_encoding(gt_extrinsics, gt_K, image_hw)
    n = len(pose_enc_list)
    parts = torch.zeros(3, device=gt.device)
    for i, pred in enumerate(pose_enc_list):
        w = gamma ** (n - 1 - i)
        if bool(valid_samples.any()):
            p, g = pred[valid_samples].float(), gt[valid_samples]
            t = (p[..., :3] - g[..., :3]).abs().clamp(max=clamp_translation).mean()
            r = (p[..., 3:7] - g[..., 3:7]).abs().mean()
            f = (p[..., 7:] - g[..., 7:]).abs().mean()
            parts = parts + w * torch.stack([t, r, f])
        else:  # keep the graph (and every rank's backward) alive on an empty batch
            parts = parts + 0.0 * pred.sum()
    parts = parts / n
    total = weights[0] * parts[0] + weights[1] * parts[1] + weights[2] * parts[2]
    return {"loss_camera": total, "loss_T": parts[0].detach(), "loss_R": parts[1].detach(), "loss_FL": parts[2].detach()}


def _quantile_filter(x: Tensor, q: float, min_kept: int = 1000) -> Tensor:
    """The official ``filter_by_quantile``: with more than ``min_kept`` values, clamp at 100 and keep those
    below the ``q`` quantile (nearest rank), if more than ``min_kept`` remain; ``q <= 0`` keeps all."""
    if q <= 0 or x.numel() <= min_kept:
        return x
    x = x.clamp(max=100)
    k = int(round(q * (x.numel() - 1))) + 1
    thr = torch.kthvalue(x.detach().flatten(), k).values
    kept = x[x < thr]
    return kept if kept.numel() > min_kept else x


def regression_loss(pred: Tensor, gt: Tensor, valid: Tensor, conf: Tensor, alpha: float = 0.2, gamma: float = 1.0,
                    valid_range: float = 0.98, min_valid: int = 100) -> tuple[Tensor, Tensor]:
    """Confidence-weighted ``gamma |r| c - alpha log c`` and plain ``|r|`` over the valid pixels of all frames
    (``pred``/``gt`` ``[B, S, H, W, C]``, ``valid``/``conf`` ``[B, S, H, W]``, ``r`` the L2 error over C), each
    averaged after the quantile cut; fewer than ``min_valid`` valid pixels give zero. Returns (conf, reg)."""
    if int(valid.sum()) < min_valid:
        zero = 0.0 * (pred.sum() + conf.sum())
        return zero, zero
    r = (gt[valid] - pred[valid]).norm(dim=-1)
    c = conf[valid]
    return (_quantile_filter(gamma * r * c - alpha * torch.log(c), valid_range).mean(),
            _quantile_filter(r, valid_range).mean())


def _gradient_loss(pred: Tensor, gt: Tensor, valid: Tensor) -> Tensor:
    # [N, H, W, C]: finite differences of the masked residual where both neighbours are valid, / valid count
    m = valid[..., None].to(pred.dtype).expand_as(pred)
    d = (pred - gt) * m
    gx = ((d[:, :, 1:] - d[:, :, :-1]).abs() * (m[:, :, 1:] * m[:, :, :-1])).clamp(max=100)
    gy = ((d[:, 1:] - d[:, :-1]).abs() * (m[:, 1:] * m[:, :-1])).clamp(max=100)
    count = m.sum()
    return (gx.sum() + gy.sum()) / count.clamp(min=1.0)


def gradient_loss_multi_scale(pred: Tensor, gt: Tensor, valid: Tensor, scales: int = 4) -> Tensor:
    """The gradient-matching term at strides 1, 2, 4, ... (``scales``), averaged (``[B, S, H, W, C]`` inputs)."""
    B, S, H, W, C = pred.shape
    p, g, v = pred.reshape(B * S, H, W, C), gt.reshape(B * S, H, W, C), valid.reshape(B * S, H, W)
    total = 0.0
    for s in range(scales):
        st = 2**s
        total = total + _gradient_loss(p[:, ::st, ::st], g[:, ::st, ::st], v[:, ::st, ::st])
    return total / scales


@dataclass
class VGGTLoss:
    """The official multitask loss (camera + depth [+ point]) on one batch.

    ``batch``: ``images [B, S, 3, H, W]``, ``T_cam_world [B, S, 4, 4]``, ``K [B, S, 3, 3]`` (VGGT's pixel
    convention), ``depth [B, S, H, W]``, ``valid [B, S, H, W]``. ``out``: the model's dict.
    """

    camera_weight: float = 5.0
    depth_weight: float = 1.0
    point_weight: float = 0.0              # the official default leaves the point head untrained
    gamma: float = 0.6
    camera_part_weights: tuple[float, float, float] = (1.0, 1.0, 0.5)
    alpha: float = 0.2
    valid_range: float = 0.98
    gradient_scales: int = 4
    min_valid_pixels: int = 100
    scale_by: str = "points"               # "baseline" for a calibration-conditioned model (the unit it is given)
    # "points": the dense terms of a scale_by="baseline" model in the points unit (prediction and target divided by the
    # target's mean point distance in baseline units), so close pairs (depth ~4 baselines) weigh as far ones (~1)
    depth_loss_unit: str = "given"

    def __post_init__(self) -> None:
        if self.depth_loss_unit not in ("given", "points"):
            raise ValueError(f"depth_loss_unit must be 'given' or 'points'; got {self.depth_loss_unit!r}")

    def _dense(self, pred: Tensor, conf: Tensor, gt: Tensor, valid: Tensor, name: str) -> tuple[Tensor, dict[str, Tensor]]:
        c, r = regression_loss(pred, gt, valid, conf, self.alpha, 1.0, self.valid_range)
        g = gradient_loss_multi_scale(pred, gt, valid, self.gradient_scales)
        return c + r + g, {f"loss_conf_{name}": c, f"loss_reg_{name}": r, f"loss_grad_{name}": g}

    def __call__(self, out: dict, batch: dict) -> tuple[Tensor, dict[str, float]]:
        H, W = batch["images"].shape[-2:]
        extr, depth, pts, scale = normalize_ground_truth(batch["T_cam_world"], batch["depth"], batch["K"], batch["valid"],
                                                         scale_by=self.scale_by)
        valid = batch["valid"]
        pred_depth, pred_pts = out.get("depth"), out.get("world_points")
        if self.depth_loss_unit == "points" and self.scale_by != "points":
            # w [B]: the target's mean point distance (the points unit's scale, in metres) in the given unit; the
            # scale stays the given poses' to set. From the points already normalised: no second unprojection.
            w = (_mean_point_distance(pts, valid, POINT_COUNT_EPS) * scale).clamp(1e-6, 1e6) / scale
            depth, pts = depth / w[:, None, None, None], pts / w[:, None, None, None, None]
            pred_depth = None if pred_depth is None else pred_depth / w[:, None, None, None, None]
            pred_pts = None if pred_pts is None else pred_pts / w[:, None, None, None, None]
        logs: dict[str, Tensor] = {}
        total = 0.0
        if self.camera_weight and "pose_enc_list" in out:
            samples = valid[:, 0].flatten(1).sum(-1) > self.min_valid_pixels
            cam = camera_loss(out["pose_enc_list"], extr, batch["K"], (H, W), samples, self.gamma, self.camera_part_weights)
            total = total + self.camera_weight * cam["loss_camera"]
            logs.update(cam)
        if self.depth_weight and "depth" in out:
            d, parts = self._dense(pred_depth, out["depth_conf"], depth[..., None], valid, "depth")
            total = total + self.depth_weight * d
            logs.update(parts)
        if self.point_weight and "world_points" in out:
            p, parts = self._dense(pred_pts, out["world_points_conf"], pts, valid, "point")
            total = total + self.point_weight * p
            logs.update(parts)
        if not isinstance(total, Tensor):
            raise ValueError("VGGTLoss: no loss term applies (weights all 0 or the model ran none of the heads)")
        return total, {k: float(v.detach()) for k, v in logs.items()} | {"loss": float(total.detach())}
