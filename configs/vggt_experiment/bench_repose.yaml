# @package _global_
# The benchmark VGGT's recipe on more distinct camera pairs (the committed model saw 540 and its poses
# overfit them): the same model, steps and schedule as vggt_experiment=bench, on demonstrations whose
# camera pair is re-drawn every 4 frames (argus_bench.generate repose_every=4), so with frame_stride 4
# nearly every training frame has its own pair, and on twice the layouts.
#   python -m training.vggt.train vggt_experiment=bench_repose
defaults:
  - /vggt_experiment/bench
  - _self_

output_dir: outputs/vggt_bench_repose
data:
  roots: [data/vggt_pick_place_diverse_repose4_cpu64, data/vggt_stack_diverse_repose4_cpu64]
