# @package _global_
# The calibrated benchmark VGGT warm-started from the committed equation-1 model (issue 24): vggt_experiment=
# bench_calib_mixed's data and losses, every weight initialised from checkpoints/vggt_bench (whose depth shape is
# 0.054 AbsRel at each view's best scale, against 0.089 for bench_calib_mixed from scratch) and the zero-initialised
# calibration adapter added, so it starts as that model and learns depth in the units of the known baseline.
#   make vggt-tabletop-mixed-data && python -m training.vggt.train vggt_experiment=bench_calib_mixed_ft
defaults:
  - /vggt_experiment/bench_calib_mixed
  - _self_

output_dir: outputs/vggt_bench_calib_mixed_ft
steps: 4000
model:
  weights: checkpoints/vggt_bench
optim:
  lr: 1.0e-4
