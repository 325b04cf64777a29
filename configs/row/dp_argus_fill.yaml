# @package _global_
# Study row dp_argus_fill: DP + ARGUS whose splats grow to meet their neighbours in the source image (the layer's
# fill_gaps, at most 2 px), the ablation behind the fixed regime's losses far from region (a) (issues 22, 23): seen from
# the canonical camera, surfaces the input cameras saw obliquely (a box top, a peg's side) are sampled more coarsely
# than one point per pixel and render as a lattice of holes whose pattern changes with the cameras. Coverage IoU
# against the fixed pair's view on peg-insert-side-v3, region (e): 0.85 -> 0.89 (results/diagnosis/metaworld/).
# Validation layouts (env.seed=1, tabletop, fixed, seed 1): 84% against dp_argus' 66% (results/diagnosis/fixed80/):
# kept, so the tables and the chart report it.
#   python train.py experiment=cpu row=dp_argus_fill dataset.task=pick_place dataset.regime=fixed seed=1
#   python -m study run methods=dp_argus_fill regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_fill
preprocess:
  layer:
    fill_gaps: true
    max_radius: 2.0
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, gap-filling footprints"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 11
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false                # Meta-World: 70% against dp_argus' 74% on pick-place-v3's validation layouts: not in its recipe
