"""Reconstruction from sensor (or simulator) depth with known calibration.

Besides the metric world-frame cloud, it can *emulate a learned model's output* for ablations:
the cloud expressed in the first camera's frame, multiplied by an unknown scale, with the
predicted poses perturbed by noise. The alignment path then runs exactly as it does for VGGT.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from argus.geometry import (
    grid_subsample, invert_rigid, pose_from_axis_angle, subsample_intrinsics, transform_points, unproject_depth,
)
from argus.reconstruction.base import Reconstruction, ReconstructionOutput

__all__ = ["DepthReconstruction"]


class DepthReconstruction(Reconstruction):
    """Unproject depth ``[B, V, H, W]`` (metres) with the known ``K`` and ``T_world_cam``.

    Args:
        emulate_model_frame: express the output like VGGT's: in view 0's camera frame, scaled by
            ``scale``, with predicted poses ``T_model_cam`` instead of the metric world frame.
        scale: the emulated model's unknown scale (model units per metre).
        pose_noise_deg: std of the rotation error (degrees, random axis) added to each predicted
            pose of views 1..V-1; view 0 defines the model frame and stays exact, as in VGGT.
        pose_noise_m: std of the translation error per axis (metres, before scaling).
        stride: keep every ``stride``-th pixel in each direction (a cheaper, sparser cloud).
        seed: seed of the pose noise; None (default) draws afresh every call, the frame-to-frame
            jitter of a learned model; an int repeats the same draw (reproducible ablations).

    A view's points move with its perturbed pose (they are placed by the *predicted* camera), so
    pose noise shows up as misregistration between views, the jitter the paper reports.
    """

    needs_depth = True

    def __init__(
        self,
        emulate_model_frame: bool = False,
        scale: float = 1.0,
        pose_noise_deg: float = 0.0,
        pose_noise_m: float = 0.0,
        stride: int = 1,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a finite positive number; got {scale}")
        if pose_noise_deg < 0 or pose_noise_m < 0:
            raise ValueError(f"pose_noise_deg and pose_noise_m must be >= 0; got {pose_noise_deg}, {pose_noise_m}")
        if int(stride) < 1:
            raise ValueError(f"stride must be a positive int; got {stride}")
        self.emulate_model_frame = bool(emulate_model_frame)
        self.scale = float(scale)
        self.pose_noise_deg = float(pose_noise_deg)
        self.pose_noise_m = float(pose_noise_m)
        self.stride = int(stride)
        self.seed = seed

    def _pose_noise(self, B: int, V: int, like: Tensor) -> Tensor:
        """Random rigid perturbations ``[B, V, 4, 4]`` (identity for view 0)."""
        g = torch.Generator().manual_seed(self.seed) if self.seed is not None else None
        axis = torch.nn.functional.normalize(torch.randn(B, V, 3, generator=g, dtype=torch.float64), dim=-1)
        angle = torch.randn(B, V, 1, generator=g, dtype=torch.float64) * math.radians(self.pose_noise_deg)
        trans = torch.randn(B, V, 3, generator=g, dtype=torch.float64) * self.pose_noise_m * self.scale
        axis[:, 0], trans[:, 0] = 0.0, 0.0
        return pose_from_axis_angle(axis * angle, trans).to(like)

    def reconstruct(self, images: Tensor, intrinsics: Tensor, extrinsics: Tensor, depth: Tensor | None) -> ReconstructionOutput:
        if depth is None:
            raise ValueError("depth must be given to DepthReconstruction ([B, V, H, W] metres); got None")
        st = self.stride
        if st > 1:  # pixel centres st*j + (st-1)//2; the subsampled K maps them to the new grid exactly
            depth, images = grid_subsample(depth, st), grid_subsample(images, st)
            intrinsics = subsample_intrinsics(intrinsics, st)
        B, V, h, w = depth.shape
        valid = torch.isfinite(depth) & (depth > 0)
        d = torch.where(valid, depth, torch.zeros_like(depth))
        cam = unproject_depth(d, intrinsics).reshape(B, V, h * w, 3)
        colors = images.permute(0, 1, 3, 4, 2)
        conf = valid.to(depth.dtype)
        if not self.emulate_model_frame:
            pts = transform_points(extrinsics, cam).view(B, V, h, w, 3)
            return ReconstructionOutput(
                points=pts, confidence=conf, colors=colors, T_model_cam=extrinsics, valid=valid,
                depth=d, intrinsics=intrinsics, pred_intrinsics=intrinsics, metric_world=True,
            )
        T_model_world = invert_rigid(extrinsics[:, :1])  # view 0 is the model frame
        T_model_cam = T_model_world @ extrinsics
        T_model_cam[..., :3, 3] *= self.scale  # the model's unknown scale
        if self.pose_noise_deg > 0 or self.pose_noise_m > 0:
            T_model_cam = T_model_cam @ self._pose_noise(B, V, T_model_cam)
        pts = transform_points(T_model_cam, cam * self.scale).view(B, V, h, w, 3)
        return ReconstructionOutput(
            points=pts, confidence=conf, colors=colors, T_model_cam=T_model_cam, valid=valid,
            depth=d * self.scale, intrinsics=intrinsics, pred_intrinsics=intrinsics, metric_world=False,
        )
