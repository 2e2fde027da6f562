#!/usr/bin/env bash
# The Slurm launcher end to end on a real (one-node) Slurm: starts munged, slurmctld and slurmd on
# this machine (scripts/slurm/local-cluster.sh), runs a sweep of 2 grid points × 2 seeds of
# `train bc` through sbatch, follows it with `sweep status`, kills one array task with scancel,
# checks that status reports it, re-submits (only that point goes out again, and it resumes from
# its checkpoint), and checks `sweep summary`. The daemons are stopped whatever happens. If Slurm
# cannot start here, this fails with the reason.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
W=${WIRESORT_BIN:-$ROOT/target/debug/wiresort}
[ -x "$W" ] || { echo "slurm test: $W not built (cargo build -p wiresort-cli)" >&2; exit 1; }
TMP=$(mktemp -d /tmp/wiresort-slurm.XXXXXX)
CLUSTER=$TMP/cluster
cleanup() {
  bash "$ROOT/scripts/slurm/local-cluster.sh" stop "$CLUSTER" || true
  rm -rf "$TMP"
}
trap cleanup EXIT
say() { printf '[slurm test] %s\n' "$*"; }
die() {
  echo "[slurm test] FAILED: $*" >&2
  [ -d "$TMP/work/sweep/slurm" ] && for f in "$TMP"/work/sweep/slurm/*.log; do [ -f "$f" ] && { echo "--- $f" >&2; tail -n 15 "$f" >&2; }; done
  exit 1
}

say "starting a one-node Slurm in $CLUSTER"
eval "$(bash "$ROOT/scripts/slurm/local-cluster.sh" start "$CLUSTER")"
export SLURM_CONF
sinfo

mkdir -p "$TMP/work" && cd "$TMP/work"
"$W" --quiet collect --sticks 1 --episodes 4 --seed 0 --out tiny.h5 >/dev/null
# Array task 0 (epochs 4000, a few seconds per 1000 epochs) runs long enough to be cancelled
# after its first checkpoint; the epochs-2 points end in seconds.
sweep() {
  "$W" --quiet sweep run --out sweep --seeds 0,1 --grid epochs=4000,2 --final-episodes 2 --threads 1 \
    --launcher slurm --cpus-per-task 1 --mem 200M --time 00:10:00 -- \
    train bc --dataset tiny.h5 --hidden 32,32 --batch-size 64
}
status_of() { "$W" sweep status sweep --json | python3 -c "import json,sys; print({r['point']: r['status'] for r in json.load(sys.stdin)}['$1'])"; }
# Deadlines in wall-clock seconds, scaled by WIRESORT_SLURM_TIMEOUT_SCALE (default 1) for slow
# or loaded machines.
SCALE=${WIRESORT_SLURM_TIMEOUT_SCALE:-1}
wait_for() {  # POINT STATUS SECONDS
  local end=$(( $(date +%s) + $3 * SCALE ))
  while [ "$(date +%s)" -le "$end" ]; do [ "$(status_of "$1")" = "$2" ] && return 0; sleep 0.5; done
  die "point $1 is '$(status_of "$1")' after $(( $3 * SCALE )) s, expected '$2'"
}

say "submitting 2 grid points x 2 seeds"
out=$(sweep); echo "$out"
echo "$out" | grep -q "submitted array job .* (4 tasks: 0-3)" || die "expected one array job of 4 tasks"
victim=epochs4000_seed0
wait_for $victim running 120
# Let it write a checkpoint (one per epoch) before it is killed.
end=$(( $(date +%s) + 120 * SCALE ))
until [ -f sweep/$victim/train_state.safetensors ] || [ "$(date +%s)" -gt "$end" ]; do sleep 0.2; done
[ -f sweep/$victim/train_state.safetensors ] || die "no checkpoint of $victim after $(( 120 * SCALE )) s"
task=$("$W" sweep status sweep --json | python3 -c "import json,sys; print({r['point']: r['slurm_task'] for r in json.load(sys.stdin)}['$victim'])")
say "cancelling $victim (array task $task)"
scancel "$task" || die "scancel $task failed"
wait_for $victim "failed (cancelled)" 120
for p in epochs4000_seed1 epochs2_seed0 epochs2_seed1; do wait_for $p done 600; done
"$W" sweep status sweep

say "re-submitting: only the cancelled point goes out again"
out=$(sweep); echo "$out"
echo "$out" | grep -q "1 to run" || die "expected 1 point to run"
echo "$out" | grep -q "(1 tasks: 0)" || die "expected only array index 0 to be submitted"
wait_for $victim done 600
grep -q '"attempts": 2' sweep/points/$victim.json || die "$victim did not record its second attempt"
log=$(ls -t sweep/slurm/*_0.log | head -n 1)
grep -q "resum" "$log" || die "$victim did not resume from its checkpoint (log $log)"
out=$(sweep); echo "$out"
echo "$out" | grep -q "0 to run" || die "a finished sweep re-submitted points"
"$W" sweep status sweep

say "summary"
"$W" sweep summary sweep
python3 - <<'EOF' || die "summary.json is wrong"
import json
g = json.load(open("sweep/summary.json"))
assert [x["group"] for x in g] == ["epochs=4000", "epochs=2"], g
for x in g:
    assert x["seeds"] == [0, 1] and x["missing"] == 0 and x["episodes"] == [2, 2], x
    assert abs(x["stats"]["mean"] - sum(x["success"]) / 2) < 1e-12, x
EOF
"$W" --quiet report sweep >/dev/null
[ -s sweep/sweep.png ] && grep -q "95 % interval" sweep/report.md || die "report of the sweep lacks its table or plot"
say "ok"
