# @package _global_
# Study row dp_argus_erase: DP + ARGUS with coverage erasing in training (policy.augment_erase: half the views lose a
# random rectangle to the background), the ablation behind "the fixed regime loses (c) and (d) where a tenth of the
# canonical view is not what the training cameras covered" (issue 23). Tune on validation layouts (env.seed=1).
#   python train.py experiment=cpu row=dp_argus_erase dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_erase regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_erase
policy:
  augment_erase: 0.5
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, coverage erasing (ablation)"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 45
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation: the tables show it, the bar chart does not
