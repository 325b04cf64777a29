"""The calibration a robot knows, fed into VGGT: a zero-initialised adapter on the aggregator's input tokens.

VGGT predicts its cameras, and equation 1 takes the metric scale from their baseline; a small VGGT's
relative poses are its weakest output. A robot knows its intrinsics and extrinsics, so a calibration-
conditioned VGGT (``VGGTConfig(calibration_adapter=True)``) is given them, as MapAnything, Pi3X and
OmniVGGT condition on known cameras:

- each frame's camera token gets an embedding of the known camera's pose encoding (VGGT's ``absT_quaR_FoV``:
  translation, quaternion, field of view, relative to the first camera);
- each patch token gets an embedding of the Plücker ray (direction, moment) through the patch centre, in the
  first camera's frame.

Both embeddings end in a zero-initialised linear layer, so at initialisation the model computes exactly what
the plain VGGT computes (a pretrained VGGT fine-tunes from where it is). The translations are given in the
units the caller picks; :class:`~argus.reconstruction.VGGTReconstruction` divides them by the largest camera
baseline, so the model predicts depth in baseline units and the known baseline turns it into metres.
"""

from __future__ import annotations

from torch import Tensor, nn

from argus.checks import check_shape
from argus.geometry import invert_rigid, largest_baseline_pair, plucker_rays, scale_intrinsics
from argus.models.vggt.pose_encoding import extri_intri_to_pose_encoding, extrinsics_to_T_model_cam, vggt_to_argus_intrinsics

__all__ = ["CalibrationAdapter", "calibration_inputs", "check_calibration_for", "known_cameras_in_baseline_units"]


def known_cameras_in_baseline_units(T_cam_world: Tensor) -> tuple[Tensor, Tensor]:
    """The unit a calibration-conditioned VGGT is given its cameras in (and predicts depth in): the largest baseline.

    The one place it is defined; the reconstruction backend, the VGGT trainer and its loss all read it here.

    Args:
        T_cam_world: ``[B, S, 4, 4]`` world-to-camera, metres, any world frame.

    Returns:
        ``extrinsics [B, S, 3, 4]`` ``T_cam_first`` (camera-from-first-camera, VGGT's convention) with translations
        divided by ``b``, and ``b [B]`` the largest distance between two camera centres (metres; 0 when they coincide,
        and then the translations are not finite: the caller refuses it).
    """
    rel = T_cam_world @ invert_rigid(T_cam_world[:, :1])  # camera <- first camera
    b = largest_baseline_pair(invert_rigid(rel))[1]
    extr = rel[..., :3, :].clone()
    extr[..., :3, 3] = extr[..., :3, 3] / b[:, None, None]
    return extr, b


def calibration_inputs(intrinsics: Tensor, extrinsics: Tensor, image_hw: tuple[int, int], patch_size: int) -> tuple[Tensor, Tensor]:
    """What the adapter reads, from the known cameras of the model's input images.

    Args:
        intrinsics: ``[B, S, 3, 3]`` of the ``H x W`` input images, VGGT's pixel convention (integer centres).
        extrinsics: ``[B, S, 3, 4]`` ``T_cam_first`` (VGGT's convention: camera-from-first-camera, OpenCV axes),
            in the caller's units (the reconstruction backend: baselines).
        image_hw: ``(H, W)``; ``patch_size``: the ViT patch.

    Returns:
        ``pose_encoding [B, S, 9]`` and ``rays [B, S, (H/p)*(W/p), 6]`` (unit direction and moment o x d through each
        patch centre, first camera's frame, patches in the aggregator's row-major order).
    """
    dims = check_shape(intrinsics, "intrinsics", ("B", "S", 3, 3), "[B, S, 3, 3]")
    check_shape(extrinsics, "extrinsics", (dims["B"], dims["S"], 3, 4), f"[B, S, 3, 4] with B={dims['B']}, S={dims['S']}")
    H, W = image_hw
    pose = extri_intri_to_pose_encoding(extrinsics, intrinsics, (H, W))
    K_patch = scale_intrinsics(vggt_to_argus_intrinsics(intrinsics), 1.0 / patch_size, 1.0 / patch_size)
    rays = plucker_rays(K_patch, extrinsics_to_T_model_cam(extrinsics), (H // patch_size, W // patch_size))
    return pose, rays.flatten(-2).transpose(-1, -2)


def _zero_mlp(d_in: int, dim: int) -> nn.Sequential:
    mlp = nn.Sequential(nn.Linear(d_in, dim), nn.GELU(), nn.Linear(dim, dim))
    nn.init.zeros_(mlp[2].weight)
    nn.init.zeros_(mlp[2].bias)
    return mlp


class CalibrationAdapter(nn.Module):
    """Embeddings of the known cameras added to the aggregator's camera and patch tokens (zero at init).

    Args:
        embed_dim: the aggregator's token width C.
    """

    def __init__(self, embed_dim: int) -> None:
        super().__init__()
        self.camera = _zero_mlp(9, embed_dim)
        self.rays = _zero_mlp(6, embed_dim)

    def forward(self, pose_encoding: Tensor, rays: Tensor) -> tuple[Tensor, Tensor]:
        """``pose_encoding [B, S, 9]``, ``rays [B, S, N, 6]`` -> additions to the camera tokens ``[B*S, 1, C]``
        and to the patch tokens ``[B*S, N, C]`` (the aggregator's flattened frame order)."""
        cam = self.camera(pose_encoding.to(self.camera[0].weight.dtype))
        pat = self.rays(rays.to(self.rays[0].weight.dtype))
        return cam.flatten(0, 1)[:, None], pat.flatten(0, 1)


def check_calibration_for(model_has_adapter: bool, given: bool) -> None:
    """The one rule: a calibration-conditioned model needs its calibration, a plain one takes none."""
    if model_has_adapter and not given:
        raise ValueError("intrinsics / extrinsics: this VGGT is calibration-conditioned (calibration_adapter=true) and "
                         "needs the known cameras, [B, S, 3, 3] intrinsics and [B, S, 3, 4] T_cam_first extrinsics; got None")
    if given and not model_has_adapter:
        raise ValueError("intrinsics / extrinsics: this VGGT has no calibration adapter (calibration_adapter=false) and "
                         "predicts its own cameras; pass no calibration, or build it with calibration_adapter=true")
