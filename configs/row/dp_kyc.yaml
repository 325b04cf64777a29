# @package _global_
# Study row dp_kyc: KYC's first version here: Plücker ray maps (scale 1) beside each raw image; relative actions, as the KYC
# paper (the preprocessing's default). 0/10 at its own cameras (fixed regime); the study's KYC row is now
# dp_kyc_absolute_ray_scaled (docs/kyc.md), this one stays for its committed cells.
#   python train.py experiment=cpu row=dp_kyc dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC, first version (rays x 1, relative actions)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 60
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
