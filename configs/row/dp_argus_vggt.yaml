# @package _global_
# Study row dp_argus_vggt: RGB only: ARGUS's canonical view from the benchmark VGGT's point maps instead of sensor depth.
#   python train.py experiment=cpu row=dp_argus_vggt dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_vggt
defaults:
  - override /policy: dp
  - override /preprocess: argus
  - override /reconstruction: vggt

method: dp_argus_vggt
reconstruction:                 # the benchmark's own VGGT (make vggt-tabletop), in training and evaluation
  weights: checkpoints/vggt_bench
  image_width: null
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS from RGB only (benchmark VGGT)"
  reads: "RGB only"             # what the head reads at test time (the protocol tables say it)
  order: 20
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
