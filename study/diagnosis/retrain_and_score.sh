#!/bin/bash
# Retrain a fixed-regime study cell as the study does (same recipe, seed, data), evaluate it into a scratch
# file, then score its offline chunk error on training and held-out episodes (all frames / episode starts)
# and at step 1,500. Run from the repository root:
#   results/diagnosis/kyc_fixed/retrain_and_score.sh kyc_absolute preprocess=kyc policy.action_mode=absolute method=dp_kyc_absolute
#   results/diagnosis/kyc_fixed/retrain_and_score.sh none preprocess=none method=dp_none
set -euo pipefail
name=$1; shift
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=outputs/kyc_diag/$name
T=data/bench_pick_place_fixed_cpu64
H=data/bench_pick_place_fixed_cpu64_heldout_seed7
.venv/bin/python train.py experiment=cpu policy=dp "$@" dataset.task=pick_place dataset.regime=fixed seed=0 \
  final_eval.enabled=true final_eval.results_file=$R/results.json hydra.run.dir=$R progress=false \
  $( [ -f $R/checkpoints/last.pt ] && echo resume=true )
[ -f $H/meta/info.json ] || .venv/bin/python -m argus_bench.generate task=pick_place regime=fixed episodes=40 root=$H seed=7 image_size=64 workers=0
for starts in true false; do
  .venv/bin/python -m study.offline checkpoint=$R/checkpoints/last.pt root=$T starts=$starts > $R/offline_train_starts_$starts.json
  .venv/bin/python -m study.offline checkpoint=$R/checkpoints/last.pt root=$H starts=$starts > $R/offline_heldout_starts_$starts.json
done
.venv/bin/python -m study.offline checkpoint=$R/checkpoints/step_0001500.pt root=$T starts=true > $R/offline_train_starts_true_step1500.json
