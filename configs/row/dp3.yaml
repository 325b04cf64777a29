# @package _global_
# Study row dp3: DP3 (Ze et al., RSS 2024): the sensor-depth cloud in the robot base frame through the calibration,
# cropped to the workspace, 512 farthest points, DP3's point encoder (xyz, 64-d) into plain DP's head (conditional
# UNet, actions, noise schedule of the recipe). Deviation from DP3: the state enters raw, as in every DP row, not
# through DP3's 64-d state MLP (configs/preprocess/cloud.yaml, policies/dp/point_encoder.py).
#   python train.py experiment=cpu row=dp3 dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp3
defaults:
  - override /policy: dp
  - override /preprocess: cloud

method: dp3
row:                            # read by study/ (grid and tables), not by training
  label: "DP3 (sensor-depth cloud, calibration)"
  order: 95
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
