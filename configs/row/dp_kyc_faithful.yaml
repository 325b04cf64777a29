# @package _global_
# Study row dp_kyc_faithful: KYC as its Diffusion Policy code has it, where the CPU recipe allows (docs/kyc.md): the
# rays beside each raw image through a fresh 9-channel stem, one image encoder shared by the cameras (the rays tell
# them apart), and per-sample crops of random size resized with nearest neighbours (KYC's "virtual cameras"). Still
# the recipe's 1-stage encoder, 3,500 steps, 64 px and relative actions (KYC: 4 stages, ~300k steps, 256 px, deltas).
#   python train.py experiment=cpu row=dp_kyc_faithful dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_kyc_faithful
defaults:
  - override /policy: dp
  - override /preprocess: kyc

method: dp_kyc_faithful
preprocess:
  shared_encoder: true
policy:
  crop_mode: resized
row:                            # read by study/ (grid and tables), not by training
  label: "DP + KYC as its code (shared encoder, per-sample resized crops)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 62
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
