# @package _global_
# Study row dp_kyc_absolute: Diagnosis: KYC's rays with DP's absolute actions (results/diagnosis/kyc_fixed/).
#   python train.py experiment=cpu row=dp_kyc_absolute dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc_absolute
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_absolute
policy:
  action_mode: absolute         # KYC's rays with DP's actions
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC rays, absolute actions (diagnosis)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 70
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation / diagnosis: the tables show it, the bar chart does not
