#!/bin/bash
# DAgger rounds at a fixed budget, N = 1 sticks (docs/results.md, issue 22): BASE DART demos, then
# ROUNDS rounds of EPR policy-driven episodes, each round trained on the aggregate; extra collect
# options in DAGGER_ARGS (e.g. "--beta 0.3"), the binary in BIN (default target/release/wiresort).
#   bash scripts/analysis/dagger_rounds.sh OUT_DIR [BASE ROUNDS EPR EPOCHS TRAIN_SEED]
set -euo pipefail
W=$1; BASE=${2:-100}; ROUNDS=${3:-4}; EPR=${4:-25}; EPOCHS=${5:-200}; TSEED=${6:-0}
B=${BIN:-target/release/wiresort}
mkdir -p $W
[ -f $W/agg0.h5 ] || $B collect --sticks 1 --episodes $BASE --order fixed --seed 0 --action-noise 0.1 --workers 1 --out $W/agg0.h5 --quiet
for r in $(seq 0 $ROUNDS); do
  if [ ! -f $W/r$r/model.safetensors ]; then
    /usr/bin/time -f "train r$r %e s" $B train bc --dataset $W/agg$r.h5 --out $W/r$r --epochs $EPOCHS --seed $TSEED --threads 1 --quiet
  fi
  if [ $r -lt $ROUNDS ]; then
    n=$((r+1))
    [ -f $W/agg$n.h5 ] || $B collect --dagger $W/r$r --include $W/agg$r.h5 --episodes $EPR --seed $((100+n)) --workers 1 --out $W/agg$n.h5 --quiet ${DAGGER_ARGS:-}
  fi
done
for s in 1000 7; do
  $B eval --checkpoint $W/r$ROUNDS --episodes 100 --seed $s --workers 1 --out $W/r$ROUNDS/eval_$s.json --quiet | tail -2
done
