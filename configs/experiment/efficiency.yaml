# @package _global_
# Paper comparison: data efficiency (demonstrations) for ARGUS vs the baselines.
#   python train.py -m experiment=efficiency dataset.root=data/bench_pick_place_diverse_{25,50,100} preprocess=argus,none,kyc
# (or generate the subsets with argus_bench.generate episodes=25/50/100 and sweep dataset.root)
defaults:
  - override /dataset: tabletop
  - override /policy: dp
  - override /env: tabletop

steps: 50000
batch_size: 64
save_freq: 10000
eval_freq: 25000
