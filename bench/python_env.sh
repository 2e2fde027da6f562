#!/usr/bin/env bash
# Environment throughput from Python against Rust, side by side in one run: one env
# (`wiresort.WireSortEnv` vs `wiresort bench env --envs 1`) and the vector env with 16 envs on
# 2 threads (`wiresort.WireSortVectorEnv` vs `--envs 16 --threads 2`), alternated twice; with
# `--robosuite`, also robosuite 1.5.2 `Lift` stepped from Python (bench/robosuite_env.py, its own
# venv, installed on first use).
#
#   bash bench/python_env.sh [--steps N] [--task sticks|cables] [--objects N] [--robosuite]
#
# Uses the release build and the release wheel of scripts/setup.sh.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
STEPS=3000 TASK=sticks OBJECTS=1 ROBOSUITE=0
while [ $# -gt 0 ]; do
  case "$1" in
    --steps) STEPS=$2; shift 2 ;;
    --task) TASK=$2; shift 2 ;;
    --objects) OBJECTS=$2; shift 2 ;;
    --robosuite) ROBOSUITE=1; shift ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
PY=third_party/venv/bin/python
"$PY" -c "import wiresort" 2>/dev/null && [ -x target/release/wiresort ] || bash scripts/setup.sh
if [ "$ROBOSUITE" = 1 ]; then
  RS_VENV=bench/.venv-robosuite
  if ! "$RS_VENV/bin/python" -c "import robosuite" 2>/dev/null; then
    python3 -m venv "$RS_VENV"
    "$RS_VENV/bin/pip" install -q robosuite==1.5.2 mujoco==3.3.7
  fi
fi
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
BIN=./target/release/wiresort
for round in 1 2; do
  $BIN bench env --task "$TASK" --sticks "$OBJECTS" --steps "$STEPS" --envs 1 --json > "$out/rs1_$round.json"
  "$PY" bench/python_env.py --task "$TASK" --objects "$OBJECTS" --steps "$STEPS" > "$out/py1_$round.json"
  $BIN bench env --task "$TASK" --sticks "$OBJECTS" --steps "$((4 * STEPS))" --envs 16 --threads 2 --json > "$out/rs16_$round.json"
  "$PY" bench/python_env.py --task "$TASK" --objects "$OBJECTS" --steps "$((4 * STEPS))" --envs 16 --threads 2 > "$out/py16_$round.json"
  if [ "$ROBOSUITE" = 1 ]; then
    "$RS_VENV/bin/python" bench/robosuite_env.py --steps "$STEPS" 2>/dev/null | tail -1 > "$out/robosuite_$round.json"
  fi
done
"$PY" - "$out" "$STEPS" "$TASK" "$OBJECTS" <<'PY'
import json, os, statistics, subprocess, sys
d, steps, task, n = sys.argv[1:]
load = lambda k: [json.load(open(f"{d}/{k}_{r}.json")) for r in (1, 2)] if os.path.exists(f"{d}/{k}_1.json") else None
m = lambda runs, key: statistics.mean(r[key] for r in runs)
sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
print(f"commit {sha}, task {task} N = {n}, mean of 2 alternating rounds\n")
print("| what | envs | steps/s | steps/CPU-s | Python / Rust (steps/s) |")
print("|---|---|---|---|---|")
rows = [("Rust WireSortEnv", "rs1", None), ("Python WireSortEnv", "py1", "rs1"),
        ("Rust VecEnv (2 threads)", "rs16", None), ("Python WireSortVectorEnv (2 threads)", "py16", "rs16"),
        ("robosuite 1.5.2 Lift OSC_POSE", "robosuite", None)]
runs = {k: load(k) for _, k, _ in rows}
for name, k, peer in rows:
    r = runs[k]
    if r is None:
        continue
    ratio = f"{m(r, 'steps_per_second') / m(runs[peer], 'steps_per_second'):.2f}×" if peer else ""
    print(f"| {name} | {r[0].get('envs', 1)} | {m(r, 'steps_per_second'):.0f} | {m(r, 'steps_per_cpu_second'):.0f} | {ratio} |")
if runs["robosuite"]:
    x = m(runs["py1"], "steps_per_cpu_second") / m(runs["robosuite"], "steps_per_cpu_second")
    print(f"\nwiresort from Python / robosuite Lift, control steps per CPU-second: {x:.1f}×")
PY
