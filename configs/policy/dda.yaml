# 3D Diffuser Actor (Ke et al. 2024); fields of policies.dda.DDAConfig.
# preprocess=none: scene from sensor depth (classical 3DDA); preprocess=argus: ARGUS's aligned cloud.
_target_: policies.dda.DDAConfig
_convert_: all
n_obs_steps: 1
horizon: 16
n_action_steps: 8
embed_dim: 120
num_heads: 4                    # head dim must be divisible by 6 (3D rotary)
num_layers: 4
scene_layers: 1
ffn_mult: 4
encoder_stages: 1
num_scene_points: 256
depth_stride: 2
workspace: ${dataset.workspace}
position_dims: [0, 1, 2]
yaw_dim: ${oc.select:dataset.yaw_dim,null}
gripper_dim: -1
num_train_timesteps: 100
position_beta_schedule: scaled_linear
rotation_beta_schedule: squaredcos_cap_v2
inference_scheduler: DDPM
num_inference_steps: 100
loss_weight_position: 30.0
loss_weight_rotation: 10.0
loss_weight_gripper: 1.0
