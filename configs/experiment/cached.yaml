# @package _global_
# DP on the precomputed canonical view (python -m policies.cache ...): as fast as plain DP.
defaults:
  - override /dataset: bench
  - override /preprocess: argus
  - override /env: bench

cache:
  enabled: true
