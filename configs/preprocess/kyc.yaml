# @package _global_
# KYC (Jiang et al. 2025): Plücker ray maps (robot base frame) concatenated to each raw image (9 channels),
# crops applied jointly, trained on relative actions.
preprocess:
  _target_: policies.preprocess.KYCPreprocess
  cameras: ${dataset.cameras}
policy:
  action_mode: relative
