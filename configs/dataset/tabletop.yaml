defaults:
  - override /canonical@_global_.canonical: fit   # the canonical camera frames this dataset's box

# The MuJoCo tabletop benchmark's demonstrations (argus_bench.tabletop). The config's own root (default_root) is
# generated on first use as `generate` says (400 at 64 px: ~3 min on 2 cores); a root you name must exist, unless
# dataset.generate_missing=true. Or write one yourself:
#   python -m argus_bench.generate task=pick_place regime=diverse episodes=100 root=data/my_pick_place
task: pick_place                # pick_place | stack
regime: diverse                 # fixed | diverse
repo_id: argus/tabletop_${dataset.task}_${dataset.regime}
default_root: ${paths.data_dir}/tabletop_${dataset.task}_${dataset.regime}_cpu64
root: ${dataset.default_root}
generate_missing: auto          # auto: generate default_root when missing | true: also a root you name | false: never
cameras: [cam0, cam1]
in_memory: auto
hint: python -m argus_bench.generate task=${dataset.task} regime=${dataset.regime} episodes=${oc.select:dataset.generate.episodes,100} root=${dataset.root}
generate:
  kind: tabletop
  episodes: 400
  image_size: 64
  seed: 0
canonical:
  # canonical=fit (default here): the camera frames `box`, the tasks' placement area (argus_bench.tabletop.tasks
  # OBJ_X x OBJ_Y) and working height, seen from `direction` (azimuth, elevation) degrees: above the
  # middle region (c) (azimuth 90: image axes along the table's), where every region's cameras see the
  # same surfaces; 55 degrees, not top-down, so the cube stays visible beside the gripper as it descends
  # (DP + ARGUS, validation layouts: 10/10 and 10/10 at the training cameras and in (a), against 8/10 and
  # 7/10 at 75 degrees; docs/cpu_recipe.md).
  box: [[0.36, -0.2, 0.0], [0.64, 0.2, 0.12]]
  direction: [90.0, 55.0]
  fov_deg: 45.0
  margin: 0.03
  image_size: [64, 64]
  # canonical=perspective / orthographic (look_at): an explicit pose instead
  eye: [0.57, 0.39, 0.69]
  target: [0.5, 0.0, 0.05]
  extent: 0.8
# ARGUS keeps the points inside this box (the placement area + 8 cm, up to 0.4 m): the same scene from every region
workspace: [[0.28, -0.28, -0.02], [0.72, 0.28, 0.4]]
splat_radius_m: 0.008            # point footprint: about one input pixel at the cameras' distance (no holes)
yaw_dim: 3                      # action = [x, y, z, yaw, gripper]
