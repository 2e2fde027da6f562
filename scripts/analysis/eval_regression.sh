#!/usr/bin/env bash
# Behaviour-preservation check of a change: evaluates every committed policy under results/
# (BC, DPFM-BC, ensembles, residual and SAC runs) with two wiresort binaries on the same
# held-out seed and compares the evaluation JSON byte for byte.
#
#   scripts/analysis/eval_regression.sh OLD_BIN NEW_BIN [EPISODES] [SEED]
#
# OLD_BIN: e.g. a release build of the commit before the change; NEW_BIN: target/release/wiresort.
# EPISODES (default 2) per checkpoint, SEED (default 1000). Prints one line per checkpoint and
# exits 1 when any evaluation differs (or fails with one binary only).
set -uo pipefail
OLD=${1:?OLD_BIN}; NEW=${2:?NEW_BIN}; EPISODES=${3:-2}; SEED=${4:-1000}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$ROOT"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
same=0; differ=0
while IFS= read -r f; do
  dir=$(dirname "$f")
  a="$tmp/old.json"; b="$tmp/new.json"
  "$OLD" --quiet eval --checkpoint "$dir" --episodes "$EPISODES" --seed "$SEED" --workers 1 --json >"$a" 2>"$a.err"; ra=$?
  "$NEW" --quiet eval --checkpoint "$dir" --episodes "$EPISODES" --seed "$SEED" --workers 1 --json >"$b" 2>"$b.err"; rb=$?
  if [ $ra -eq $rb ] && cmp -s "$a" "$b"; then
    same=$((same + 1)); if [ $ra -eq 0 ]; then echo "same     $dir"; else echo "same     $dir (both exit $ra)"; fi
  else
    differ=$((differ + 1)); echo "DIFFERS  $dir (exit $ra / $rb)"; diff <(cat "$a" "$a.err") <(cat "$b" "$b.err") | head -5
  fi
done < <(find results -name checkpoint.json -o -name rl_policy.json | grep -v -e '/base/' -e '/members/' -e 'phase_gru' | sort)
echo "$same identical, $differ different"
[ "$differ" -eq 0 ]
