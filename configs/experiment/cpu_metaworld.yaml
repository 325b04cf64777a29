# @package _global_
# The CPU recipe (configs/experiment/cpu.yaml) on a Meta-World task, unchanged for every task:
#   python train.py experiment=cpu_metaworld dataset.task=<pick-place-v3|peg-insert-side-v3|...> \
#       dataset.regime=<fixed|diverse> preprocess=<none|argus|kyc|vista_depth> dataset.root=DIR seed=S
# The dataset is generated first when dataset.root does not exist (400 demonstrations at 64 px; failed expert
# demonstrations are dropped and counted). The canonical camera frames the task's working box (canonical=fit,
# the box from the benchmark). Tune on pick-place-v3's validation layouts only (env.seed=1); report with env.seed=0.
defaults:
  - cpu
  - override /dataset: metaworld
  - override /env: metaworld

dataset:
  default_root: ${paths.data_dir}/metaworld_${dataset.task}_${dataset.regime}_cpu64
  generate:
    kind: metaworld
    episodes: 400
    image_size: 64
    seed: 0
  canonical:
    # No random crop of the canonical view here (the tabletop keeps its 0.9). The crop shifts the 72 px view by 0-8 px
    # (2.7 cm of table, std), more than pick-place-wall-v3's puck moves (2.5 x 1.4 cm): with it the head read only
    # part of the puck's displacement. Chosen on pick-place-v3's validation layouts (fixed 78% vs 74% with the crop,
    # diverse 100% vs 94%): results/diagnosis/metaworld/README.md, "The random crop". Raw-camera heads keep theirs.
    crop_ratio: 1.0
