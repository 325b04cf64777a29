# @package _global_
# Minutes on a laptop CPU: tiny DP on the synthetic dataset.
#   python train.py experiment=smoke preprocess=argus
defaults:
  - override /dataset: synthetic
  - override /env: none

steps: 200
batch_size: 16
num_workers: 0
torch_threads: 1
save_freq: 100
log_freq: 10
device: cpu
optim:
  lr: 1.0e-3
  warmup_steps: 10
ema:
  decay: 0.999
policy:
  backbone_stages: 1
  spatial_softmax_num_keypoints: 16
  down_dims: [32, 64]
  diffusion_step_embed_dim: 32
  n_groups: 4
  num_inference_steps: 5
