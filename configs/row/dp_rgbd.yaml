# @package _global_
# Study row dp_rgbd: depth-matched control: plain DP whose encoders read each raw camera's sensor depth as a fourth
# channel (metres over a fixed range, configs/preprocess/rgbd.yaml); the same ResNet encoder, its stem widened
# to 4 channels with plain DP's RGB filters at the same seed and the depth filter their mean (stem_init=mean_extra).
#   python train.py experiment=cpu row=dp_rgbd dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_rgbd
defaults:
  - override /policy: dp
  - override /preprocess: rgbd

method: dp_rgbd
policy:
  stem_init: mean_extra
row:                            # read by study/ (grid and tables), not by training
  label: "DP, RGB-D raw cameras (sensor depth)"
  order: 52
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
