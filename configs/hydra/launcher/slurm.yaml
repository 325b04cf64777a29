# SLURM sweeps through hydra-submitit-launcher (pip install hydra-submitit-launcher==1.2.*):
#   python train.py -m hydra/launcher=slurm preprocess=argus,none,kyc seed=0,1,2
#   (python -m runner.view_cache shards are separate processes, e.g. a SLURM array; see runner/view_cache.py.)
defaults:
  - submitit_slurm

timeout_min: 1440
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 64
partition: null
account: null
qos: null
constraint: null
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
setup: []
