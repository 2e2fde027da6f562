#!/usr/bin/env bash
# Same actions, same home posture: robosuite 1.5.2 Lift/OSC_POSE vs wiresort. Prints a markdown
# table of the worst grip-site position and hand orientation error per sequence.
#
#   bash bench/robosuite_match.sh [--random N] [--record DIR]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
VENV=bench/.venv-robosuite
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import robosuite" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q robosuite==1.5.2 mujoco==3.3.7
fi
[ -x target/release/wiresort ] || bash scripts/setup.sh
"$VENV/bin/python" bench/robosuite_match.py "$@" 2> >(grep -v "robosuite WARNING\|robosuite INFO" >&2)
