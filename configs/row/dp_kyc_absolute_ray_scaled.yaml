# @package _global_
# Study row dp_kyc_absolute_ray_scaled, the study's KYC row (default): dp_kyc_absolute (KYC's rays through a fresh 9-channel stem, plain DP's absolute
# actions: 0/10 at its own cameras) with the ray channels scaled by 0.1, the one difference. With absolute actions the
# ray part of the stem's response grew to 5-7x the RGB part's spatial variance (stem probe) and broke the head; at 0.1
# it stays at a fifteenth of it (row dp_kyc_ray_scaled's probe). Deviations from KYC's code: the scale and the actions.
#   python train.py experiment=cpu row=dp_kyc_absolute_ray_scaled dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc_absolute_ray_scaled
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_absolute_ray_scaled
preprocess:
  ray_scale: 0.1
policy:
  action_mode: absolute
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC (Plücker rays x 0.1, absolute actions)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 59
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: true
