# python train.py policy=<dp|dda> preprocess=<argus|none|kyc|vista_depth> [experiment=<name>] [key=value ...]
# Resume a killed run: python train.py <same overrides> hydra.run.dir=<its directory> resume=true
defaults:
  - paths: default
  - canonical: perspective          # before dataset: dataset/tabletop.yaml switches it to fit
  - dataset: tabletop              # the MuJoCo tabletop benchmark (its default root is generated on first use)
  - policy: dp
  - preprocess: argus
  - reconstruction: depth
  - env: tabletop
  - logger: none
  - fault@final_eval.fault: none  # final_eval under a fault: fault@final_eval.fault=depth final_eval.fault.severity=2
  - _self_
  - experiment: null
  - row: null                     # a study row (configs/row/): its head, preprocessing and overrides, after the recipe

task_name: ${hydra:runtime.choices.policy}_${hydra:runtime.choices.preprocess}
output_dir: ${hydra:runtime.output_dir}
seed: 0
device: auto                    # auto | cpu | cuda | cuda:N
torch_threads: null             # torch.set_num_threads (null = torch's default)
dist_timeout_min: 120           # torchrun: how long ranks wait at a barrier while rank 0 evaluates (NCCL's default: 10)
steps: 100000
batch_size: 64
num_workers: 4
progress: true
allow_slow: false               # true: keep going on a CPU when the run would take more than a day (else: stop, naming experiment=cpu)
resume: false                   # continue from <output_dir>/checkpoints/last.pt
checkpoint_path: null           # or resume from this checkpoint file
save_freq: 5000
keep_freq: 0                    # >0: also keep checkpoints/step_<N>.pt (weights + EMA) every N steps, for learning curves
log_freq: 50
eval_freq: 0                    # closed-loop evaluation every N steps (needs env=tabletop)
method: null                    # the run's name in results tables (null: task_name, e.g. dp_argus)

final_eval:                     # after the last step: eval.py on last.pt (EMA), results in <output_dir>/eval_final
  enabled: false
  regions: [fixed, a, b, c, d, e]   # the training cameras (a diagnostic) and the paper's five regions
  episodes_per_region: 10
  seed: 0                       # 0 = the reported layouts; 1 = validation
  layouts: shared               # the layout family (argus_bench.evaluate.LAYOUTS): shared | sealed (the protocol's, 30 per region)
  recipe: null                  # set by train.py: the experiment, row and extra overrides, recorded in the results file
  results_file: null            # or write it here
  lock: null                    # a file: evaluations holding it take turns (python -m study run passes one)

optim:
  lr: 1.0e-4
  betas: [0.95, 0.999]
  eps: 1.0e-8
  weight_decay: 1.0e-6
  scheduler: cosine             # diffusers get_scheduler name
  warmup_steps: 500
  grad_clip_norm: 10.0

ema:
  enabled: true
  decay: 0.9999
  power: 0.75

value_checks: true              # false: skip the layer's checks of input *values* (each reads tensors back: a device sync)
precompute_views: false         # preprocess=argus: render each frame's canonical view once, in memory, before training
                                # (preprocess=cloud: sample each frame's DP3 cloud once)

cache:
  enabled: false                # train DP on the precomputed canonical view (python -m runner.view_cache)
  root: ${paths.cache_dir}
  raw: true                     # false: keep only the canonical view (no raw images / depth): for stock lerobot-train

debug:
  interrupt_after_step: null    # raise after this step (tests of resume)

hydra:
  run:
    dir: ${paths.log_dir}/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.log_dir}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, device, num_workers, progress, torch_threads, checkpoint_path, paths.data_dir, paths.cache_dir, paths.log_dir, dataset.root, dataset.repo_id]
