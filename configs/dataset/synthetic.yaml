# Tiny ray-cast table scene (argus_bench/raycast.py); generated on first use. For tests and CPU smoke runs.
repo_id: argus/synthetic_${dataset.regime}
default_root: ${paths.data_dir}/synthetic_${dataset.regime}
root: ${dataset.default_root}
generate_missing: auto          # auto: generate default_root when missing | true: also a root you name | false: never
regime: fixed                   # fixed | diverse (cameras jittered per episode)
cameras: [cam0, cam1]
in_memory: auto                 # auto | true | false: read parquet columns once into RAM
generate:
  kind: synthetic
  episodes: 16
  steps: 24
  image_size: [32, 32]
  seed: 0
canonical:
  eye: [0.45, 0.0, 0.78]
  target: [0.0, 0.0, 0.0]
  fov_deg: 60.0
  image_size: [32, 32]
  extent: 0.8                   # orthographic only: metres covered by the image height
workspace: null
yaw_dim: null                   # action = [x, y, z, gripper]
