#!/bin/bash
# DAgger rounds at a fixed budget, N = 1 sticks (docs/results.md, issue 22): BASE DART demos, then
# ROUNDS rounds of EPR policy-driven episodes, each round trained on the aggregate.
#   bash scripts/analysis/dagger_rounds.sh OUT_DIR [BASE ROUNDS EPR EPOCHS TRAIN_SEED]
# Environment: BIN (default target/release/wiresort); DAGGER_ARGS, extra collect options (e.g.
# "--beta 0.3"); LEARNER "bc" (default) or "dpfm"; TRAIN_ARGS, extra train options (e.g. for dpfm
# "--config h8_e4_i20 --channels 32,64,128 --cond-mlp 256,256"); EPOCHS_BY_ROUND, one epoch
# count per round overriding EPOCHS (e.g. "60 40 30").
set -euo pipefail
W=$1; BASE=${2:-100}; ROUNDS=${3:-4}; EPR=${4:-25}; EPOCHS=${5:-200}; TSEED=${6:-0}
B=${BIN:-target/release/wiresort}
read -r -a BY_ROUND <<< "${EPOCHS_BY_ROUND:-}"
mkdir -p $W
[ -f $W/agg0.h5 ] || $B collect --sticks 1 --episodes $BASE --order fixed --seed 0 --action-noise 0.1 --workers 1 --out $W/agg0.h5 --quiet
for r in $(seq 0 $ROUNDS); do
  if [ ! -f $W/r$r/model.safetensors ]; then
    e=${BY_ROUND[$r]:-$EPOCHS}
    # shellcheck disable=SC2086
    /usr/bin/time -f "train r$r %e s" $B train ${LEARNER:-bc} --dataset $W/agg$r.h5 --out $W/r$r --epochs $e --seed $TSEED --threads 1 --quiet ${TRAIN_ARGS:-}
  fi
  if [ $r -lt $ROUNDS ]; then
    n=$((r+1))
    # shellcheck disable=SC2086
    [ -f $W/agg$n.h5 ] || $B collect --dagger $W/r$r --include $W/agg$r.h5 --episodes $EPR --seed $((100+n)) --workers 1 --out $W/agg$n.h5 --quiet ${DAGGER_ARGS:-}
  fi
done
for s in 1000 7; do
  $B eval --checkpoint $W/r$ROUNDS --episodes 100 --seed $s --workers 1 --out $W/r$ROUNDS/eval_$s.json --quiet | tail -2
done
