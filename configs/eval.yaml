# python eval.py checkpoint=<run>/checkpoints/last.pt [env.episodes_per_region=10] [env.regions=[a,b]] [env.seed=1]
# python eval.py expert=true env.task=pick_place [env.image_size=64]   # the scripted expert through the same loop
# python eval.py checkpoint=... fault=depth fault.severity=2        # level 2 of configs/fault/depth.yaml's severities
# env.seed picks a family of layouts and cameras: 1 = validation (choose hyper-parameters), 0 = the reported one.
# env.layouts=sealed: the protocol's family instead (each region its own layouts; python -m study run layouts=sealed).
defaults:
  - paths: default
  - env: tabletop
  - fault: none                 # fault=<none|extrinsic|intrinsic|depth|dropout> fault.severity=<k> (1-based, 0 = none)
  - _self_

checkpoint: null                # a training checkpoint (or expert=true)
expert: false                   # evaluate the scripted (privileged) expert instead of a checkpoint
policy_path: null               # or a LeRobot policy: lerobot-train's <run>/checkpoints/<step>/pretrained_model
use_ema: true
sampler: null                   # 3D Diffuser Actor only: DDPM|DDIM instead of the trained config's sampler
inference_steps: null           # ... and its number of denoising steps
device: auto
method: null                    # row label in the table (default: the run's policy_preprocess)
progress: true
results_file: null               # also write results.json here (e.g. results/cpu_recipe/<name>.json, committed)
out_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: ${paths.log_dir}/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.log_dir}/eval_multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
