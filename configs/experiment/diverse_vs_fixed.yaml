# @package _global_
# Paper comparison: training regime (fixed vs diverse cameras) x method, evaluated in all five regions.
#   python train.py -m experiment=diverse_vs_fixed dataset.regime=fixed,diverse preprocess=argus,none,kyc,vista_depth seed=0,1,2
# (vista_depth is meant for the fixed regime: it synthesises the viewpoint diversity the diverse regime has.)
defaults:
  - override /dataset: tabletop
  - override /policy: dp
  - override /env: tabletop

steps: 100000
batch_size: 64
save_freq: 10000
eval_freq: 20000
env:
  episodes_per_region: 10
