# @package _global_
# 3D Diffuser Actor on a 2-core CPU (the study's DDA rows):
#   python train.py experiment=cpu_dda preprocess=<none|argus> dataset.task=pick_place dataset.regime=diverse seed=S
# preprocess=none lifts the scene from sensor depth (classical 3DDA); preprocess=argus takes ARGUS's aligned
# cloud. Same data as experiment=cpu (400 demonstrations at 64 px, generated when dataset.root is missing).
defaults:
  - override /dataset: tabletop
  - override /policy: dda
  - override /env: tabletop

dataset:
  regime: diverse
  default_root: ${paths.data_dir}/tabletop_${dataset.task}_${dataset.regime}_cpu64
  generate:
    kind: tabletop
    episodes: 400
    image_size: 64
    seed: 0
steps: 3500
batch_size: 32
num_workers: 0
torch_threads: 1
save_freq: 500
keep_freq: 500
log_freq: 50
eval_freq: 0
device: cpu
optim:
  lr: 5.0e-4
  warmup_steps: 200
ema:
  decay: 0.999
policy:
  embed_dim: 96
  num_heads: 2                  # head dim 48: divisible by 6 (3D rotary)
  num_layers: 3
  num_scene_points: 128
  depth_stride: 2
  inference_scheduler: DDPM      # the paper's sampler, chosen on validation layouts (env.seed=1, fixed regime:
  num_inference_steps: 100      # 10/10 + 10/10 in (a) against DDIM-10's 9 + 3); results/diagnosis/dda_fixed/README.md
env:
  regions: [a]
  episodes_per_region: 10
  seed: 1                       # validation layouts while tuning; report with env.seed=0
