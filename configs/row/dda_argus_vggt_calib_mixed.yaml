# @package _global_
# Study row dda_argus_vggt_calib_mixed: 3D Diffuser Actor on ARGUS's cloud from RGB + calibration only (the calibrated
# benchmark VGGT of dp_argus_vggt_calib_mixed, checkpoints/vggt_bench_calib_mixed), beside dda_argus (sensor depth):
# the paper's "3DDA on ARGUS's cloud is comparable to 3DDA on sensor depth" (issue 24).
#   python -m study run methods=dda_argus_vggt_calib_mixed regimes=fixed
defaults:
  - override /policy: dda
  - override /preprocess: argus
  - override /reconstruction: vggt

method: dda_argus_vggt_calib_mixed
reconstruction:                 # the calibration-conditioned benchmark VGGT, in training and evaluation
  weights: checkpoints/vggt_bench_calib_mixed
  image_width: null
row:                            # read by study/ (grid and tables), not by training
  label: "3D Diffuser Actor on ARGUS's cloud from RGB + calibration (calibrated VGGT)"
  reads: "RGB + calibration"    # what the head reads at test time (the protocol tables say it)
  order: 92
  head: dda                     # recipe: experiment=<experiment>_dda (cpu_dda)
  default: false
