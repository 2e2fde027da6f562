#!/usr/bin/env bash
# Interop test: a dataset written by `wiresort collect` opens in h5py with the documented shapes,
# dtypes and attributes. Installs h5py into target/interop-venv (PyPI) on first use.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$ROOT"
BIN=${WIRESORT_BIN:-target/debug/wiresort}
[ -x "$BIN" ] || cargo build --locked -p wiresort-cli
VENV=target/interop-venv
if ! "$VENV/bin/python" -c "import h5py" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q h5py numpy
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$BIN" collect --sticks 2 --episodes 2 --order random --seed 1 --out "$tmp/d.h5" > /dev/null
"$VENV/bin/python" - "$tmp/d.h5" <<'PY'
import json, sys
import h5py, numpy as np
f = h5py.File(sys.argv[1], "r")
data = f["data"]
a = data.attrs
assert a["schema"] == "wiresort-demo", a["schema"]
assert int(a["schema_version"]) == 2
index_map = json.loads(a["obs_index_map"])
d = max(end for _, end in index_map.values())
assert d == 70, d
env_args = json.loads(a["env_args"])
assert env_args["env_kwargs"]["sticks"] == 2
for key in ["seed", "env_config_hash", "sim_version", "oracle_version", "order_mode", "wiresort_version", "total"]:
    assert key in a, key
demos = sorted(data.keys(), key=lambda k: int(k.split("_")[1]))
assert demos == ["demo_0", "demo_1"], demos
total = 0
for name in demos:
    g = data[name]
    t = int(g.attrs["num_samples"])
    total += t
    # obs and next_obs: one (T, width) array per index-map field (robomimic's obs/<key> layout).
    for key in ["obs", "next_obs"]:
        assert sorted(g[key].keys()) == sorted(index_map), (name, key, list(g[key].keys()))
        for field, (start, end) in index_map.items():
            assert g[key][field].shape == (t, end - start) and g[key][field].dtype == np.float32
    flat = {k: np.concatenate([g[k][f][()] for f in sorted(index_map, key=lambda f: index_map[f][0])], 1)
            for k in ["obs", "next_obs"]}
    assert flat["obs"].shape == (t, d)
    for key, shape, dtype in [("actions", (t, 7), np.float32), ("rewards", (t,), np.float32),
                              ("dones", (t,), np.uint8), ("success", (t,), np.uint8),
                              ("phase", (t,), np.uint8), ("active", (t,), np.uint8)]:
        assert g[key].shape == shape and g[key].dtype == dtype, (name, key, g[key].shape, g[key].dtype)
    assert g["states"].dtype == np.float64 and g["states"].shape[0] == t
    assert g["dones"][-1] == 1 and g["success"][-1] == 1
    assert np.array_equal(flat["obs"][1:], flat["next_obs"][:-1])
    assert json.loads(g.attrs["order"]) in ([0, 1], [1, 0])
assert int(a["total"]) == total
masks = [m.decode("utf-8") for m in f["mask/train"][:]] + list(f["mask/valid"].asstr()[:])
assert sorted(masks) == demos, masks
print(f"h5py interop: ok ({len(demos)} demos, {total} transitions, obs dim {d})")
PY
