# python eval.py checkpoint=<run>/checkpoints/last.pt [env.episodes_per_region=10] [env.regions=[a,b]]
defaults:
  - paths: default
  - env: bench
  - _self_

checkpoint: ???
use_ema: true
device: auto
method: null                    # row label in the table (default: the run's policy_preprocess)
progress: true
out_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: ${paths.log_dir}/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.log_dir}/eval_multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
