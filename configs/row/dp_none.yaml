# @package _global_
# Study row dp_none: Plain Diffusion Policy on the raw cameras (the baseline).
#   python train.py experiment=cpu row=dp_none dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_none
defaults:
  - override /policy: dp
  - override /preprocess: none

method: dp_none
row:                            # read by study/ (grid and tables), not by training
  label: "DP (raw cameras)"
  reads: "RGB only"             # what the head reads at test time (the protocol tables say it)
  order: 50
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: true
