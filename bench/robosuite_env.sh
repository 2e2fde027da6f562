#!/usr/bin/env bash
# Side-by-side environment throughput: robosuite 1.5.2 Lift + OSC_POSE against
# `wiresort bench env --sticks 1`, in the same run, on the same machine.
#
#   bash bench/robosuite_env.sh [STEPS]      (default 3000 control steps per measurement)
#
# Installs robosuite into bench/.venv-robosuite (mujoco 3.3.7: robosuite 1.5.2 breaks on 4.x),
# pins every library to one thread for the single-core numbers, alternates the two simulators
# twice, and prints the ratio of control steps per CPU-second plus wiresort's 1 -> 2 core scaling.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
STEPS=${1:-3000}
VENV=bench/.venv-robosuite
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import robosuite" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q robosuite==1.5.2 mujoco==3.3.7
fi
[ -x target/release/wiresort ] || bash scripts/setup.sh
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1
out=$(mktemp -d)
for round in 1 2; do
  ./target/release/wiresort bench env --sticks 1 --steps "$STEPS" --envs 1 --json > "$out/ws1_$round.json"
  taskset -c 0 "$VENV/bin/python" bench/robosuite_env.py --steps "$STEPS" 2>/dev/null | tail -1 > "$out/rs_$round.json"
  ./target/release/wiresort bench env --sticks 1 --steps "$((2 * STEPS))" --envs 2 --json > "$out/ws2_$round.json"
  ./target/release/wiresort bench env --sticks 1 --steps "$((4 * STEPS))" --envs 16 --threads 2 --json > "$out/ws16_$round.json"
done
python3 - "$out" "$STEPS" <<'PY'
import json, statistics, sys, subprocess
d, steps = sys.argv[1], sys.argv[2]
load = lambda k: [json.load(open(f"{d}/{k}_{r}.json")) for r in (1, 2)]
rs, ws1, ws2, ws16 = load("rs"), load("ws1"), load("ws2"), load("ws16")
m = lambda runs, key: statistics.mean(r[key] for r in runs)
sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
print(f"commit {sha}, {steps} control steps per run, mean of 2 alternating rounds\n")
print(f"| simulator | envs | steps/s | steps/CPU-s | µs/substep |")
print(f"|---|---|---|---|---|")
print(f"| robosuite 1.5.2 Lift OSC_POSE | 1 | {m(rs,'steps_per_second'):.0f} | {m(rs,'steps_per_cpu_second'):.0f} | {m(rs,'us_per_substep'):.1f} |")
print(f"| wiresort (1 stick) | 1 | {m(ws1,'steps_per_second'):.0f} | {m(ws1,'steps_per_cpu_second'):.0f} | {m(ws1,'us_per_substep'):.1f} |")
print(f"| wiresort (1 stick) | 2 (2 threads) | {m(ws2,'steps_per_second'):.0f} | {m(ws2,'steps_per_cpu_second'):.0f} | {m(ws2,'us_per_substep'):.1f} |")
print(f"| wiresort (1 stick) | 16 (2 threads) | {m(ws16,'steps_per_second'):.0f} | {m(ws16,'steps_per_cpu_second'):.0f} | {m(ws16,'us_per_substep'):.1f} |")
print(f"\nratio wiresort / robosuite, control steps per CPU-second: {m(ws1,'steps_per_cpu_second') / m(rs,'steps_per_cpu_second'):.1f}x")
print(f"wiresort scaling 1 -> 2 cores (steps/s): {m(ws2,'steps_per_second') / m(ws1,'steps_per_second'):.2f}x with 2 envs, {m(ws16,'steps_per_second') / m(ws1,'steps_per_second'):.2f}x with 16 envs")
PY
rm -rf "$out"
