#!/usr/bin/env bash
# One series of a data-scaling study (issue 22): collect K demos, train one policy on them with
# the same number of demo-epochs at every K, evaluate it on two held-out seeds, and add the points
# to OUT/scaling.json (`wiresort report OUT` draws the table and scaling.png).
#
#   scripts/analysis/scaling.sh OUT NAME "SERIES LABEL" LEARNER DEMO_EPOCHS "SIZES" -- COLLECT_ARGS -- TRAIN_ARGS
#
# e.g. scripts/analysis/scaling.sh scaling mlp_n2r "MLP-BC obs, N = 2 random" bc 30000 "50 100 200 500 1000" \
#        -- --sticks 2 --order random --action-noise 0.1 -- --condition obs
# Each point is OUT/NAME_K (a run directory with eval_1000.json and eval_7.json); datasets go to
# OUT/data/. Every step is skipped when its output exists, so a rerun resumes. Environment: BIN
# (default target/release/wiresort), SEED (collection and training seed, default 0), THREADS (1),
# EPISODES (evaluation episodes per seed, 100).
set -euo pipefail
usage='usage: scaling.sh OUT NAME LABEL LEARNER DEMO_EPOCHS SIZES -- COLLECT_ARGS -- TRAIN_ARGS'
out=${1:?$usage}; name=${2:?$usage}; label=${3:?$usage}; learner=${4:?$usage}
demo_epochs=${5:?$usage}; sizes=${6:?$usage}; shift 6
[ "${1:-}" = -- ] || { echo "$usage" >&2; exit 2; }; shift
collect=(); while [ $# -gt 0 ] && [ "$1" != -- ]; do collect+=("$1"); shift; done
[ "${1:-}" = -- ] && shift
train=("$@")
bin=${BIN:-target/release/wiresort}; seed=${SEED:-0}; threads=${THREADS:-1}; episodes=${EPISODES:-100}
mkdir -p "$out/data"
for k in $sizes; do
    data="$out/data/${name}_$k.h5"
    [ -f "$data" ] || "$bin" --quiet collect "${collect[@]}" --episodes "$k" --seed "$seed" --workers 1 --out "$data"
    run="$out/${name}_$k"
    epochs=$(( (demo_epochs + k - 1) / k ))
    if [ ! -f "$out/${name}_$k.trained" ]; then
        resume=(); [ -d "$run" ] && resume=(--resume)
        "$bin" --quiet train "$learner" --dataset "$data" --out "$run" --epochs "$epochs" \
            --seed "$seed" --threads "$threads" "${train[@]}" "${resume[@]}" >> "$out/${name}_$k.train.log" 2>&1
        touch "$out/${name}_$k.trained"
    fi
    for s in 1000 7; do
        [ -f "$run/eval_$s.json" ] || "$bin" --quiet eval --checkpoint "$run" --episodes "$episodes" \
            --seed "$s" --workers 1 --out "$run/eval_$s.json" > /dev/null
    done
    python3 - "$out" "$name" "$label" "$k" <<'PY'
import json, os, sys
out, name, label, k = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
evals = [f"{name}_{k}/eval_{s}.json" for s in (1000, 7)]
rates = [json.load(open(os.path.join(out, e)))["success_rate"] for e in evals]
path = os.path.join(out, "scaling.json")
doc = json.load(open(path)) if os.path.exists(path) else {"title": "Data scaling (issue 22)", "points": []}
doc["points"] = [p for p in doc["points"] if not (p["series"] == label and p["demos"] == k)]
doc["points"].append({"series": label, "demos": k, "evals": evals})
tmp = path + ".tmp"
json.dump(doc, open(tmp, "w"), indent=1)
os.replace(tmp, path)
print(f"{label}: {k} demos -> {100 * rates[0]:.0f} % / {100 * rates[1]:.0f} %")
PY
done
