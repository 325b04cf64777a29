# @package _global_
# vggt_experiment=bench_calib_mixed with its dense losses taken in the points unit (issue 24). Trained once (8,000
# steps, 1 CPU thread): no better than bench_calib_mixed (canonical AbsRel 0.160 vs 0.157, shape at the best scale
# 0.088 vs 0.089, scale error 0.123 vs 0.101; results/vggt_bench/canonical_calib_mixed_ptloss.json), so its
# weights are not committed and no study row uses it. The model is still given its cameras in baseline units and
# predicts depth in them, but each sample's depth terms are divided by its target's mean point distance, so
# region-sized pairs (depth about 4 baselines) no longer outweigh band pairs (about 1). bench_calib_mixed's depth
# shape at each view's best scale is 0.089 against the points-normalised equation-1 model's 0.054.
#   make vggt-tabletop-mixed-data && python -m training.vggt.train vggt_experiment=bench_calib_mixed_ptloss
defaults:
  - /vggt_experiment/bench_calib_mixed
  - _self_

output_dir: outputs/vggt_bench_calib_mixed_ptloss
loss:
  depth_loss_unit: points
