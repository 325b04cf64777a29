# @package _global_
# Study row dp_kyc_zero_stem_absolute: dp_kyc_zero_stem with plain DP's absolute actions. The two KYC rows that learn
# at their own cameras (dp_kyc_faithful, dp_kyc_zero_stem: 7/10, plain DP 10/10) differ from plain DP in the rays
# AND in KYC's relative actions; this row keeps only the rays (zero-initialised ray weights: the head starts as
# plain DP's), so it tells which of the two costs the gap (results/diagnosis/kyc_fixed/README.md).
#   python -m study run methods=dp_kyc_zero_stem_absolute regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_zero_stem_absolute
policy:
  stem_init: zero_extra
  action_mode: absolute
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC, ray weights zero at init, absolute actions"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 66
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation / diagnosis: the tables show it, the bar chart does not
