#!/usr/bin/env bash
# Training steps/s of the BC networks in wiresort (tch) and in PyTorch on this machine, side by
# side: the MLP of MLP-BC (batch 256) and the DPFM U-Net (flow-matching loss, horizon 8).
# Usage: bash bench/train_vs_pytorch.sh [--steps N] [--threads T] [--channels 64,128,256] [--cond-mlp 256,256]
# PyTorch comes from third_party/venv (torch==2.13.0 from PyPI, installed by scripts/setup.sh);
# it is installed there when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=300 THREADS=2 CHANNELS=64,128,256 COND_MLP=
while [[ $# -gt 0 ]]; do
  case "$1" in
    --steps) STEPS="$2"; shift 2 ;;
    --threads) THREADS="$2"; shift 2 ;;
    --channels) CHANNELS="$2"; shift 2 ;;
    --cond-mlp) COND_MLP="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
PY=third_party/venv/bin/python
if ! "$PY" -c 'import torch' 2>/dev/null; then
  python3 -m venv third_party/venv
  "$PY" -m pip install --quiet 'torch==2.13.0'
fi
[[ -x target/release/wiresort ]] || cargo build --release --locked -p wiresort-cli
W=target/release/wiresort
printf '%-6s %-12s %12s %12s %12s %8s\n' net channels params tch_ms torch_ms ratio
for net in mlp unet; do
  ours=$("$W" bench train --net "$net" --steps "$STEPS" --threads "$THREADS" --channels "$CHANNELS" ${COND_MLP:+--cond-mlp "$COND_MLP"} --json)
  theirs=$(PYTHONWARNINGS=ignore "$PY" bench/train_torch.py --net "$net" --steps "$STEPS" --threads "$THREADS" --channels "$CHANNELS" --cond-mlp "$COND_MLP")
  python3 - "$net" "$CHANNELS" "$ours" "$theirs" <<'PYEOF'
import json, sys
net, ch, ours, theirs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
assert ours["parameters"] == theirs["parameters"], f"different networks: {ours['parameters']} vs {theirs['parameters']} parameters"
ratio = ours["ms_per_step"] / theirs["ms_per_step"]
print(f"{net:<6} {ch if net == 'unet' else '-':<12} {ours['parameters']:>12} {ours['ms_per_step']:>12.2f} {theirs['ms_per_step']:>12.2f} {ratio:>8.2f}")
PYEOF
done
echo "ratio = wiresort time per step / PyTorch time per step (≤ 1.0: wiresort is as fast or faster)"
