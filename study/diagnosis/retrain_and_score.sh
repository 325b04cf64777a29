#!/bin/bash
# KYC diagnosis (results/diagnosis/kyc_fixed/): retrain a study row on the fixed regime exactly as the study does
# (experiment=cpu row=<row>, pick_place, seed 0, the same data), evaluate it with the study's protocol, then score its
# offline chunk error on the training and a held-out dataset (all frames / episode starts) and at step 1,500.
# Run from the repository root:
#   study/diagnosis/retrain_and_score.sh dp_kyc_absolute     # also runs the stem probe on it (stem_probe.txt)
#   study/diagnosis/retrain_and_score.sh dp_none             # the control
# Run directory: outputs/diagnosis/kyc_fixed/<row>. Results: results/diagnosis/kyc_fixed/<row>_rerun_eval.json,
# <row>_offline_{train,heldout}_starts_{true,false}.json, <row>_offline_train_starts_true_step1500.json.
# Further arguments go to train.py.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 <row: configs/row/<row>.yaml> [train.py overrides]" >&2; exit 2; }
row=$1; shift
[ -f configs/row/$row.yaml ] || { echo "error: row must name a file configs/row/<row>.yaml; got '$row'" >&2; exit 2; }
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=outputs/diagnosis/kyc_fixed/$row
D=results/diagnosis/kyc_fixed
T=data/bench_pick_place_fixed_cpu64
H=data/bench_pick_place_fixed_cpu64_heldout_seed7
mkdir -p $D
$PY train.py experiment=cpu row=$row "$@" dataset.task=pick_place dataset.regime=fixed seed=0 \
  final_eval.enabled=true final_eval.results_file=$D/${row}_rerun_eval.json hydra.run.dir=$R progress=false \
  $( [ -f $R/checkpoints/last.pt ] && echo resume=true )
[ -f $H/meta/info.json ] || $PY -m argus_bench.generate task=pick_place regime=fixed episodes=40 root=$H seed=7 image_size=64 workers=0
for starts in true false; do
  $PY -m study offline checkpoint=$R/checkpoints/last.pt root=$T starts=$starts > $D/${row}_offline_train_starts_$starts.json
  $PY -m study offline checkpoint=$R/checkpoints/last.pt root=$H starts=$starts > $D/${row}_offline_heldout_starts_$starts.json
done
$PY -m study offline checkpoint=$R/checkpoints/step_0001500.pt root=$T starts=true > $D/${row}_offline_train_starts_true_step1500.json
if [ "$row" = dp_kyc_absolute ]; then
  $PY -m study stem-probe checkpoint=$R/checkpoints/last.pt root=$T out=$D/stem_probe.txt
fi
