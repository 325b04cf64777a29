# @package _global_
# Study row dp_argus: Diffusion Policy on ARGUS's canonical view, rendered from sensor depth.
#   python train.py experiment=cpu row=dp_argus dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS (canonical view)"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 10
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: true
