#!/bin/bash
# KYC diagnosis, the control: retrain fixed/dp_none exactly as the study cell did (same recipe, seed, data),
# evaluate into a scratch file, then the same offline chunk errors as for the KYC head.
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=outputs/kyc_diag/none
.venv/bin/python train.py experiment=cpu policy=dp preprocess=none dataset.task=pick_place \
  dataset.regime=fixed seed=0 method=dp_none final_eval.enabled=true final_eval.results_file=$R/results.json \
  hydra.run.dir=$R progress=false $( [ -f $R/checkpoints/last.pt ] && echo resume=true )
H=data/bench_pick_place_fixed_cpu64_heldout_seed7
for starts in true false; do
  .venv/bin/python -m policies.offline checkpoint=$R/checkpoints/last.pt root=data/bench_pick_place_fixed_cpu64 starts=$starts > $R/offline_train_starts_$starts.json
  .venv/bin/python -m policies.offline checkpoint=$R/checkpoints/last.pt root=$H starts=$starts > $R/offline_heldout_starts_$starts.json
done
.venv/bin/python -m policies.offline checkpoint=$R/checkpoints/step_0001500.pt root=data/bench_pick_place_fixed_cpu64 starts=true > $R/offline_train_starts_true_step1500.json
