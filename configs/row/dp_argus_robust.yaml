# @package _global_
# Study row dp_argus_robust: DP + ARGUS (as dp_argus) trained with the faults of the evaluation's fault study as
# augmentation (policies/robust.py): each training (sample, camera) may get a bumped extrinsic (configs/fault/
# extrinsic.yaml's form) and the depth sensor's noise, invalid edges, shadows and holes (configs/fault/depth.yaml's
# form), applied to the batch's T_world_cam / depth before the layer, which then renders online. Eval is dp_argus's.
#   python train.py experiment=cpu row=dp_argus_robust dataset.task=pick_place dataset.regime=fixed seed=0
#   python -m study run methods=dp_argus_robust
# The probabilities and levels below are PROVISIONAL: to be chosen on validation layouts (env.seed=1) under the
# faults (python eval.py ... fault=<name> fault.severity=<k> env.seed=1) before any reported run.
defaults:
  - override /policy: dp
  - override /preprocess: argus

method: dp_argus_robust
precompute_views: false         # the augmentation changes the layer's input every step: views render online
preprocess:
  _target_: policies.robust.RobustArgusPreprocess
  augment:
    p_extrinsic: 0.5            # provisional
    extrinsic:                  # provisional: levels 1-3 of configs/fault/extrinsic.yaml
      - {translation_cm: 0.5, rotation_deg: 0.5}
      - {translation_cm: 1.0, rotation_deg: 1.0}
      - {translation_cm: 2.0, rotation_deg: 2.0}
    p_depth: 0.5                # provisional
    depth:                      # provisional: levels 1-3 of configs/fault/depth.yaml
      - {noise: 1, holes: 0.01}
      - {noise: 2, holes: 0.02}
      - {noise: 4, holes: 0.05}
    sensor: {}                  # argus_bench.faults.DepthSensor fields (default: the D435 of configs/fault/depth.yaml)
row:                            # read by study/ (grid and tables), not by training
  label: "DP + ARGUS, fault-augmented (extrinsic + depth)"
  order: 47
  head: dp                      # recipe: experiment=<experiment> (cpu)
  default: false
