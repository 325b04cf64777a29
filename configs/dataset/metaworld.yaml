defaults:
  - override /canonical@_global_.canonical: fit   # the canonical camera frames the task's working box

# A Meta-World benchmark dataset (argus_bench.metaworld; python -m argus_bench.generate benchmark=metaworld ...).
# Every task uses the same rules: the working box and ARGUS's workspace come from the benchmark
# (argus_bench.metaworld.tasks.WORKING_BOXES / workspace_box, tested equal to the tables below).
task: pick-place-v3             # argus_bench.metaworld.tasks.TASKS
regime: diverse                 # fixed | diverse
repo_id: argus/metaworld_${dataset.task}_${dataset.regime}
default_root: ${paths.data_dir}/metaworld_${dataset.task}_${dataset.regime}_cpu64
root: ${dataset.default_root}
generate_missing: auto          # auto: generate default_root when missing | true: also a root you name | false: never
cameras: [cam0, cam1]
in_memory: auto
hint: python -m argus_bench.generate benchmark=metaworld task=${dataset.task} regime=${dataset.regime} episodes=${oc.select:dataset.generate.episodes,100} root=${dataset.root}
generate:
  kind: metaworld
  episodes: 400
  image_size: 64
  seed: 0
# The working box of each task: the bounding box of its object, goal and hand-start positions over 32 seeded
# layouts, + 4 cm (x, y, above), down to the table top (argus_bench.metaworld.tasks.working_box).
boxes:
  pick-place-v3: [[-0.14, 0.56, 0.0], [0.14, 0.94, 0.34]]
  peg-insert-side-v3: [[-0.36, 0.36, 0.0], [0.27, 0.74, 0.2]]
  shelf-place-v3: [[-0.14, 0.46, 0.0], [0.14, 0.94, 0.35]]
  pick-place-wall-v3: [[-0.09, 0.56, 0.0], [0.09, 0.94, 0.34]]
  push-v3: [[-0.14, 0.56, 0.0], [0.14, 0.94, 0.2]]
  bin-picking-v3: [[-0.25, 0.56, 0.0], [0.17, 0.79, 0.2]]
  assembly-v3: [[-0.14, 0.55, 0.0], [0.17, 0.89, 0.2]]
  pick-out-of-hole-v3: [[-0.14, 0.46, 0.0], [0.14, 0.8, 0.34]]
# ARGUS keeps the points inside the working box + 8 cm around, 2 cm below the table top and 10 cm above
# (argus_bench.metaworld.tasks.workspace_box): the same scene from every region.
workspaces:
  pick-place-v3: [[-0.22, 0.48, -0.02], [0.22, 1.02, 0.44]]
  peg-insert-side-v3: [[-0.44, 0.28, -0.02], [0.35, 0.82, 0.3]]
  shelf-place-v3: [[-0.22, 0.38, -0.02], [0.22, 1.02, 0.45]]
  pick-place-wall-v3: [[-0.17, 0.48, -0.02], [0.17, 1.02, 0.44]]
  push-v3: [[-0.22, 0.48, -0.02], [0.22, 1.02, 0.3]]
  bin-picking-v3: [[-0.33, 0.48, -0.02], [0.25, 0.87, 0.3]]
  assembly-v3: [[-0.22, 0.47, -0.02], [0.25, 0.97, 0.3]]
  pick-out-of-hole-v3: [[-0.22, 0.38, -0.02], [0.22, 0.88, 0.44]]
canonical:
  # canonical=fit (default here): the camera frames the task's working box, seen from `direction` (azimuth,
  # elevation) degrees: above the middle region (c) (azimuth 18), as the tabletop's canonical camera sits above
  # its middle region, at the tabletop's 55 degrees (the object stays visible beside the gripper as it descends).
  box: ${dataset.boxes.${dataset.task}}
  direction: [18.0, 55.0]
  fov_deg: 45.0
  margin: 0.03
  image_size: [64, 64]
  # canonical=perspective / orthographic (look_at): an explicit pose instead (this one: pick-place-v3's box from
  # `direction` at 1 m)
  eye: [0.55, 0.93, 0.99]
  target: [0.0, 0.75, 0.17]
  extent: 0.8
workspace: ${dataset.workspaces.${dataset.task}}
splat_radius_m: 0.012           # point footprint: about one input pixel at the cameras' distance (0.75-1.3 m at 64 px)
yaw_dim: null                   # action = [x, y, z, grab effort]: no yaw
