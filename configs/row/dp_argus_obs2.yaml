# @package _global_
# Study row dp_argus_obs2: DP + ARGUS conditioned on two observation steps (the current and the previous canonical
# view) instead of the recipe's one, the second ablation behind the fixed regime's losses in (c) and (d) (issue 23):
# memory of the earlier frame may carry the approach across frames where the arm hides the cube. About twice the
# recipe's step time (docs/cpu_recipe.md). Tune on validation layouts (env.seed=1).
#   python train.py experiment=cpu row=dp_argus_obs2 dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_obs2 regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_obs2
policy:
  n_obs_steps: 2
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, two observation steps (ablation)"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 46
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation: the tables show it, the bar chart does not
