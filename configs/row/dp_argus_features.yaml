# @package _global_
# Study row dp_argus_features: End to end through the layer: rendered online at every step (several times dp_argus's cost on a CPU).
#   python train.py experiment=cpu row=dp_argus_features dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_features
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_features
preprocess:
  features: 8                   # a learned FeatureEncoder's 8 channels splatted beside RGB
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS + learned features (end to end)"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 30
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation / diagnosis: the tables show it, the bar chart does not
