# @package _global_
# Study row dp_kyc_zero_stem: KYC's rays beside each raw image, the stem's ray weights zero at init (the RGB slice as
# plain DP's stem), so the head starts as plain DP and learns what the rays add. A deviation from KYC's code, which
# starts a fresh 9-channel stem (docs/kyc.md); KYC's rays, crop and actions otherwise.
#   python train.py experiment=cpu row=dp_kyc_zero_stem dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc_zero_stem
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_zero_stem
policy:
  stem_init: zero_extra
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC, ray weights zero at init"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 65
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
