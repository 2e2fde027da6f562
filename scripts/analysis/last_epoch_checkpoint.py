"""A BC run dir whose policy is its last epoch: copies checkpoint.json and config.json and writes
the `model.*` tensors of train_state.safetensors (the state after the last finished epoch) as
model.safetensors (issue 22: how much the kept epoch matters).

    python3 scripts/analysis/last_epoch_checkpoint.py RUN_DIR OUT_DIR
"""
import json, shutil, struct, sys, os
src, dst = sys.argv[1], sys.argv[2]
os.makedirs(dst, exist_ok=True)
for f in ["checkpoint.json", "config.json"]:
    shutil.copy(os.path.join(src, f), dst)
raw = open(os.path.join(src, "train_state.safetensors"), "rb").read()
n = struct.unpack("<Q", raw[:8])[0]
header = json.loads(raw[8:8 + n]); data = raw[8 + n:]
out_h, blobs, off = {}, [], 0
for k, v in sorted(header.items()):
    if not k.startswith("model."):
        continue
    a, b = v["data_offsets"]; blob = data[a:b]
    out_h[k[len("model."):]] = {"dtype": v["dtype"], "shape": v["shape"], "data_offsets": [off, off + len(blob)]}
    blobs.append(blob); off += len(blob)
hb = json.dumps(out_h).encode(); hb += b" " * ((8 - len(hb) % 8) % 8)
with open(os.path.join(dst, "model.safetensors"), "wb") as f:
    f.write(struct.pack("<Q", len(hb))); f.write(hb); [f.write(b) for b in blobs]
