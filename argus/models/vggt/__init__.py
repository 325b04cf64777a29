"""VGGT (Wang et al., CVPR 2025; facebookresearch/vggt) re-implemented for ARGUS.

Computes what the official model computes and loads its checkpoint (``facebook/VGGT-1B``)::

    from argus.models.vggt import VGGT, preprocess_images, pose_encoding_to_extri_intri

    model = VGGT.from_pretrained("facebook/VGGT-1B", heads=("camera", "depth"))
    pre = preprocess_images(images, intrinsics)            # [B, V, 3, h, w], K for h x w
    out = model(pre.images)
    extrinsic, intrinsic = pose_encoding_to_extri_intri(out["pose_enc"], pre.images.shape[-2:])
"""

from argus.models.vggt.config import (
    CameraHeadConfig,
    ConfigKeyError,
    DPTHeadConfig,
    PatchEmbedConfig,
    TrackHeadConfig,
    VGGTConfig,
)
from argus.models.vggt.geometry import depth_to_cam_points, unproject_depth_map_to_point_map
from argus.models.vggt.loading import (
    DEFAULT_REPO_ID,
    LoadReport,
    load_vggt_state_dict,
    read_state_dict,
    resolve_weights,
)
from argus.models.vggt.model import HEADS, VGGT
from argus.models.vggt.pose_encoding import (
    argus_to_vggt_intrinsics,
    extri_intri_to_pose_encoding,
    extrinsics_to_T_model_cam,
    matrix_to_quat_xyzw,
    pose_encoding_to_extri_intri,
    quat_xyzw_to_matrix,
    vggt_to_argus_intrinsics,
)
from argus.models.vggt.preprocess import PreprocessResult, preprocess_images, preprocessed_size

__all__ = [
    "VGGT",
    "VGGTConfig",
    "PatchEmbedConfig",
    "CameraHeadConfig",
    "DPTHeadConfig",
    "TrackHeadConfig",
    "ConfigKeyError",
    "HEADS",
    "DEFAULT_REPO_ID",
    "LoadReport",
    "load_vggt_state_dict",
    "read_state_dict",
    "resolve_weights",
    "pose_encoding_to_extri_intri",
    "extri_intri_to_pose_encoding",
    "quat_xyzw_to_matrix",
    "matrix_to_quat_xyzw",
    "vggt_to_argus_intrinsics",
    "argus_to_vggt_intrinsics",
    "extrinsics_to_T_model_cam",
    "depth_to_cam_points",
    "unproject_depth_map_to_point_map",
    "PreprocessResult",
    "preprocess_images",
    "preprocessed_size",
]
