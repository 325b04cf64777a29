# @package _global_
# Study row dp_argus_crop: DP + ARGUS with the 0.9 random crop of the canonical view. Meta-World's recipe until
# session 36 (its cells then were results/metaworld/<task>/<regime>/dp_argus/); on the tabletop it is dp_argus. The
# crop shifts the 72 px view by 0-8 px (2.7 cm of table, std), more than pick-place-wall-v3's puck moves (2.5 x 1.4
# cm): with it the head followed only part of the puck's displacement (grasp-probe A = [[0.43, 0.78], [0.14, 0.46]],
# without it ~0.9 I): results/diagnosis/metaworld/README.md, "The random crop".
#   python train.py experiment=cpu_metaworld row=dp_argus_crop dataset.task=pick-place-wall-v3 dataset.regime=fixed seed=0
#   python -m study run benchmark=metaworld methods=dp_argus_crop tasks=pick-place-wall-v3 regimes=fixed
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_crop
dataset:
  canonical:
    crop_ratio: 0.9
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, random crop (Meta-World's previous recipe)"
  reads: "sensor depth"         # what the head reads at test time (the protocol tables say it)
  order: 12
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
  chart: false                  # an ablation: the tables show it, the bar chart does not
