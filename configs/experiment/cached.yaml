# @package _global_
# DP on the precomputed canonical view (python -m runner.view_cache ...): as fast as plain DP.
defaults:
  - override /dataset: tabletop
  - override /preprocess: argus
  - override /env: tabletop

cache:
  enabled: true
