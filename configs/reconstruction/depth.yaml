# Metric point maps from sensor depth and the known calibration (no learned model).
# emulate_model_frame/scale/pose_noise_*: emulate a learned backend's frame, scale and pose error.
_target_: argus.reconstruction.DepthReconstruction
emulate_model_frame: false
scale: 1.0
pose_noise_deg: 0.0
pose_noise_m: 0.0
stride: 1
