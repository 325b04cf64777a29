# @package _global_
# Study row dp_vista_depth: VISTA-style novel-view augmentation re-rendered from the sensor depth (an oracle-depth upper bound).
#   python train.py experiment=cpu row=dp_vista_depth dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_vista_depth
defaults:
  - override /policy: dp
  - override /preprocess: vista_depth

method: dp_vista_depth
row:                            # read by study/ (grid and tables), not by training
  label: "DP + vista_depth (oracle-depth view augmentation)"
  reads: "RGB only (sensor depth in training)"  # what the head reads at test time (the protocol tables say it)
  order: 80
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: true
