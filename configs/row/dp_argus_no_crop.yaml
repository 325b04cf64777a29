# @package _global_
# Study row dp_argus_no_crop: DP + ARGUS without the recipe's random crop of the canonical view (crop_ratio 1), the
# ablation behind pick-place-wall-v3's fixed-regime losses (issue 22). The 0.9 crop of the 72 px view shifts it by
# 0-8 px (2.7 cm std of table) independently of the scene, more than the wall task's puck moves (2.5 x 1.4 cm
# std); with it the head follows only part of the puck's displacement (grasp-probe A = [[0.43, 0.78], [0.14, 0.46]]),
# without it as the expert does (A ~ 0.9 I): results/diagnosis/metaworld/README.md, "The random crop". The tabletop
# recipe kept the crop because without it the head memorised its 200 layouts (docs/cpu_recipe.md).
#   python train.py experiment=cpu_metaworld row=dp_argus_no_crop dataset.task=pick-place-wall-v3 dataset.regime=fixed seed=0
#   python -m study run benchmark=metaworld methods=dp_argus_no_crop tasks=pick-place-wall-v3 regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_no_crop
policy:
  crop_ratio: 1.0
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, no random crop (ablation)"
  order: 12
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation: the tables show it, the bar chart does not
