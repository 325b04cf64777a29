# @package _global_
# Study row dp_argus_vggt_calib: RGB only, with the robot's calibration: ARGUS's canonical view from the
# calibration-conditioned benchmark VGGT (make vggt-tabletop; issue 24), which is given each view's K and the
# known relative poses and predicts depth in the known baseline's units, so equation 1's scale is 1.
#   python train.py experiment=cpu row=dp_argus_vggt_calib dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_vggt_calib regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus
  - override /reconstruction: vggt

method: dp_argus_vggt_calib
reconstruction:                 # the calibration-conditioned benchmark VGGT, in training and evaluation
  weights: checkpoints/vggt_bench_calib
  image_width: null
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS from RGB + calibration (calibrated benchmark VGGT)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 21
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # a diagnosis: the tables show it, the bar chart does not
