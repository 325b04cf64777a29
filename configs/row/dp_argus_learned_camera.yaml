# @package _global_
# Study row dp_argus_learned_camera: End to end through the layer: the canonical camera learned with the head.
#   python train.py experiment=cpu row=dp_argus_learned_camera dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_learned_camera
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_learned_camera
canonical:
  learnable: true               # the canonical camera's pose trained by the policy loss
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, learned canonical camera"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 40
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation / diagnosis: the tables show it, the bar chart does not
