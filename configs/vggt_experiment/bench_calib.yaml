# @package _global_
# The benchmark VGGT, calibration-conditioned (issue 24): the recipe and data of vggt_experiment=bench_repose,
# with the known cameras fed into the aggregator (argus/models/vggt/calibration.py); its depth comes out in
# units of the known largest baseline, so no scale is estimated. Trained from scratch like the committed model.
#   python -m training.vggt.train vggt_experiment=bench_calib      (make vggt-tabletop)
defaults:
  - /vggt_experiment/bench_repose
  - _self_

output_dir: outputs/vggt_bench_calib
model:
  calibration_adapter: true
