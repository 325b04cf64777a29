# @package _global_
# The calibration-conditioned benchmark VGGT on both kinds of camera pair (issue 24's next step): vggt_experiment=
# bench_calib's recipe, on its band pairs (baseline median 0.62 m) and on region-sized pairs anywhere on the band
# (argus_bench.generate ... repose_pairs=local: median 0.16 m, the evaluation's). bench_calib saw only the first
# kind, so its depth in units of the baseline was out of range wherever a pair is close (every region, the fixed
# regime). Trained and committed as checkpoints/vggt_bench_calib_mixed (make vggt-tabletop-mixed):
#   make vggt-tabletop-mixed-data && python -m training.vggt.train vggt_experiment=bench_calib_mixed
defaults:
  - /vggt_experiment/bench_calib
  - _self_

output_dir: outputs/vggt_bench_calib_mixed
data:
  roots: [data/vggt_pick_place_diverse_repose4_cpu64, data/vggt_stack_diverse_repose4_cpu64,
          data/vggt_pick_place_local_repose4_cpu64, data/vggt_stack_local_repose4_cpu64]
