# @package _global_
# Paper comparison: reconstruction source for the canonical view and for 3D Diffuser Actor's cloud.
#   python train.py -m experiment=depth_comparison reconstruction=depth,vggt policy=dp,dda
#   python train.py -m experiment=depth_comparison reconstruction.emulate_model_frame=true reconstruction.pose_noise_deg=0,1,2
defaults:
  - override /dataset: tabletop
  - override /preprocess: argus
  - override /env: tabletop

steps: 100000
batch_size: 64
save_freq: 10000
eval_freq: 20000
