# @package _global_
# Study row dp_argus_vggt_calib_mixed: dp_argus_vggt_calib with the calibrated benchmark VGGT trained on band
# pairs and on region-sized pairs (vggt_experiment=bench_calib_mixed, checkpoints/vggt_bench_calib_mixed; issue
# 24): the first calibrated model saw only far-apart pairs and every region pair is close.
#   python -m study run methods=dp_argus_vggt_calib_mixed regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus
  - override /reconstruction: vggt

method: dp_argus_vggt_calib_mixed
reconstruction:                 # the calibration-conditioned benchmark VGGT, in training and evaluation
  weights: checkpoints/vggt_bench_calib_mixed
  image_width: null
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS from RGB + calibration (calibrated VGGT, band + region pairs)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 22
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
