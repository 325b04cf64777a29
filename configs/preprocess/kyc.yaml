# KYC (Jiang et al. 2025): Plücker ray maps (robot base frame) concatenated to each raw image (9 channels),
# crops applied jointly. KYC trains on relative actions: KYCPreprocess.default_action_mode = relative, taken by
# heads whose policy.action_mode is null (the default); set policy.action_mode explicitly to override.
_target_: policies.preprocess.KYCPreprocess
cameras: ${dataset.cameras}
shared_encoder: false           # true: one encoder for all cameras, as KYC's DP (docs/kyc.md)
ray_scale: 1.0                  # factor on the ray channels (KYC's code: 1, unnormalised); row dp_kyc_ray_scaled: 0.1
# Framed views (the rays follow the crop):
#   '+preprocess.frame={box: ${dataset.canonical.box}, margin: ${dataset.canonical.margin}, size: [64, 64]}'
# (policies.framing; left out here, not null, so the checkpoints trained before it keep their signature)
