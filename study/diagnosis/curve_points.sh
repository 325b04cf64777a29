#!/bin/bash
# Learning-curve points of a fixed-regime cell, cheaper than `python -m study run curves` (which scores every kept
# checkpoint at the training cameras and (a)-(e)): by default the training cameras only, for each kept checkpoint not
# yet scored; with REGIONS and STEPS, the full evaluation at those steps (e.g. around ARGUS's 80% point).
#   study/diagnosis/curve_points.sh <method> <seed> [REGIONS, e.g. "[fixed,a,b,c,d,e]"] [STEPS, e.g. 1500,2000]
# Files: results/pick_place/fixed/<method>/curve/seed<S>_step<N>.json (the report reads both kinds).
set -o pipefail
cd "$(dirname "$0")/../.."; export OMP_NUM_THREADS=1; source .venv/bin/activate
method=$1; seed=$2; regions=${3:-[fixed]}; steps=${4:-}
run=outputs/study/pick_place/fixed/$method/seed$seed
for ck in $run/checkpoints/step_*.pt; do
  step=$(basename $ck .pt | sed 's/step_0*//')
  [ -n "$steps" ] && [[ ",$steps," != *",$step,"* ]] && continue
  dest=results/pick_place/fixed/$method/curve/seed${seed}_step$(printf %07d $step).json
  if [ -f $dest ] && [ "$regions" = "[fixed]" ]; then continue; fi
  python eval.py checkpoint=$ck env.regions=$regions env.episodes_per_region=10 env.seed=0 method=$method results_file=$dest \
    env.videos_per_region=0 progress=false hydra.run.dir=$run/eval_curve/step_$step 2>&1 | grep "| $method"
done
