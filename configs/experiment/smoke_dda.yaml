# @package _global_
# Tiny 3D Diffuser Actor on the synthetic dataset (CPU minutes).
#   python train.py experiment=smoke_dda preprocess=none
defaults:
  - override /dataset: synthetic
  - override /policy: dda

steps: 200
batch_size: 16
num_workers: 0
torch_threads: 1
save_freq: 100
log_freq: 10
device: cpu
optim:
  lr: 5.0e-4
  warmup_steps: 10
ema:
  decay: 0.999
policy:
  embed_dim: 48
  num_heads: 2
  num_layers: 2
  ffn_mult: 2
  num_scene_points: 48
  depth_stride: 2
  num_inference_steps: 5
