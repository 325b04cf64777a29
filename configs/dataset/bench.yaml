# A MuJoCo benchmark dataset (argus.bench.generate). Generate it first:
#   python -m argus.bench.generate task=pick_place regime=diverse episodes=100 root=data/bench_pick_place_diverse
task: pick_place                # pick_place | stack
regime: diverse                 # fixed | diverse
repo_id: argus/bench_${dataset.task}_${dataset.regime}
root: ${paths.data_dir}/bench_${dataset.task}_${dataset.regime}
cameras: [cam0, cam1]
in_memory: auto
hint: python -m argus.bench.generate task=${dataset.task} regime=${dataset.regime} episodes=100 root=${dataset.root}
generate: null
canonical:                      # above the middle of the five evaluation regions, looking at the table
  eye: [0.57, 0.39, 0.69]
  target: [0.5, 0.0, 0.05]
  fov_deg: 50.0
  image_size: [96, 96]
  extent: 0.8
workspace: [[0.0, -0.5, -0.02], [1.0, 0.5, 0.5]]
yaw_dim: 3                      # action = [x, y, z, yaw, gripper]
