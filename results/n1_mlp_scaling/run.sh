#!/usr/bin/env bash
# Data scaling of N = 1 MLP-BC: 50 … 1,000 demos (σ 0.1, seed 0), the same number of
# demo-epochs (40,000) each, evaluated on seeds 1000 and 7; writes scaling/scaling.json.
set -euo pipefail
W=/work/main/target/release/wiresort
mkdir -p scaling
points=()
for k in 50 100 200 500 1000; do
  ds=n1_${k}_s0.1.h5
  [ $k = 200 ] && ds=n1_200_s0.1.h5
  [ -f $ds ] || $W --quiet collect --sticks 1 --episodes $k --order fixed --seed 0 --action-noise 0.1 --workers 1 --out $ds
  e=$((40000 / k))
  d=scaling/mlp_n1_$k
  [ -f $d/model.safetensors ] || $W --quiet train bc --dataset $ds --out $d --epochs $e --seed 0 --threads 1 > $d.train.log 2>&1
  for seed in 1000 7; do
    [ -f $d/eval_$seed.json ] || $W --quiet eval --checkpoint $d --episodes 100 --seed $seed --workers 1 --out $d/eval_$seed.json > /dev/null
  done
  python3 -c "import json; a=json.load(open('$d/eval_1000.json')); b=json.load(open('$d/eval_7.json')); print('$d', a['success_rate'], b['success_rate'], a['failures_by_phase'])"
  points+=("{\"series\": \"MLP-BC obs, N = 1\", \"demos\": $k, \"evals\": [\"mlp_n1_$k/eval_1000.json\", \"mlp_n1_$k/eval_7.json\"]}")
done
(IFS=,; echo "{\"title\": \"Data scaling, N = 1 sticks, DART σ 0.1 demos\", \"points\": [${points[*]}]}") > scaling/scaling.json
$W report scaling --force
