#!/usr/bin/env bash
# Picks a training run's checkpoint by closed-loop success instead of validation loss.
#
#   scripts/analysis/select_snapshot.sh RUN_DIR [EPISODES] [SEED] [WORKERS]
#
# RUN_DIR must have been trained with `--snapshot-every K`. Evaluates RUN_DIR's own checkpoint
# (best validation loss) and every RUN_DIR/snapshots/epoch_NNNN on EPISODES episodes (default 50)
# of evaluation seed SEED (default 500: keep it apart from the seeds you report), writes
# RUN_DIR/selection.json and prints one line per checkpoint and the chosen one (highest success,
# the earlier epoch on ties). Then evaluate the chosen folder on your test seeds.
# Environment: BIN (default target/release/wiresort).
set -euo pipefail
run=${1:?usage: select_snapshot.sh RUN_DIR [EPISODES] [SEED] [WORKERS]}
episodes=${2:-50}
seed=${3:-500}
workers=${4:-1}
bin=${BIN:-target/release/wiresort}
[ -d "$run/snapshots" ] || { echo "$run/snapshots: none (train with --snapshot-every K)" >&2; exit 2; }
rows=()
for dir in "$run" "$run"/snapshots/epoch_*; do
    out="$dir/select_${seed}_${episodes}.json"
    [ -f "$out" ] || "$bin" eval --checkpoint "$dir" --episodes "$episodes" --seed "$seed" \
        --workers "$workers" --out "$out" --quiet > /dev/null
    rows+=("$dir" "$out")
done
python3 - "$run" "$seed" "$episodes" "${rows[@]}" <<'PY'
import json, sys
run, seed, episodes, rest = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
table = []
for d, f in zip(rest[::2], rest[1::2]):
    r = json.load(open(f))
    meta = json.load(open(f"{d}/checkpoint.json"))
    rate = r["success_rate"] if "success_rate" in r else r["success"]
    table.append({"checkpoint": d, "epoch": meta["epoch"], "valid_loss": meta["valid_loss"], "success": rate})
for t in table:
    print(f'{t["checkpoint"]:<48} epoch {t["epoch"]:>4}  valid {t["valid_loss"]:.5f}  success {100 * t["success"]:.0f} %')
best = max(table, key=lambda t: (t["success"], -t["epoch"]))
print(f'chosen: {best["checkpoint"]} (epoch {best["epoch"]}, {100 * best["success"]:.0f} % on {episodes} episodes of seed {seed})')
json.dump({"seed": seed, "episodes": episodes, "checkpoints": table, "chosen": best}, open(f"{run}/selection.json", "w"), indent=2)
PY
