# @package _global_
# Study row dp_kyc: KYC: Plücker ray maps beside each raw image; relative actions, as the KYC paper (the preprocessing's default).
#   python train.py experiment=cpu row=dp_kyc dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC (Plücker rays, relative actions)"
  order: 60
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: true
