# @package _global_
# The CPU recipe: Diffusion Policy that learns a benchmark task on a 2-core CPU in under 45 minutes.
#   python train.py experiment=cpu preprocess=<none|argus|kyc|vista_depth> dataset.task=<pick_place|stack> \
#       dataset.regime=<fixed|diverse> dataset.root=DIR seed=S
# The dataset is generated first when dataset.root does not exist (400 demonstrations at 64 px, ~3 min).
# Why these values (measured; see docs/cpu_recipe.md): x0 ("sample") prediction learns the action chunk
# several times faster than epsilon prediction at this budget; one observation step and 64 px halve and
# quarter the encoder cost, which is nearly all of a step; the canonical view is rendered once per frame.
defaults:
  - override /dataset: tabletop
  - override /policy: dp
  - override /env: tabletop

dataset:
  regime: fixed
  default_root: ${paths.data_dir}/tabletop_${dataset.task}_${dataset.regime}_cpu64
  generate:
    kind: tabletop
    episodes: 400
    image_size: 64
    seed: 0
  canonical:                    # 72 px with an 8% margin: the 0.9 random crop (64 px) keeps the placement area
    image_size: [72, 72]
    margin: 0.08
    crop_ratio: 0.9             # the head's random crop of the canonical view (without it the head memorised its 200 layouts)
steps: 3500
batch_size: 64
num_workers: 0
torch_threads: 1
save_freq: 500
keep_freq: 500                  # weights-only checkpoints for the learning curves (python -m study run curves)
log_freq: 50
eval_freq: 0
device: cpu
precompute_views: true
optim:
  lr: 1.0e-3
  warmup_steps: 200
ema:
  decay: 0.999
policy:
  n_obs_steps: 1
  backbone_stages: 1
  spatial_softmax_num_keypoints: 32
  down_dims: [64, 128, 256]
  diffusion_step_embed_dim: 64
  crop_ratio: null              # the preprocessing decides: 0.9 for raw cameras and the (72 px, margin 8%) canonical view
  prediction_type: sample
  num_inference_steps: 10
env:
  regions: [a]
  episodes_per_region: 10
  seed: 1                       # validation layouts while tuning; report with env.seed=0
