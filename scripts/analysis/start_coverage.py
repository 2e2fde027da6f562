"""How well a dataset's start states cover an evaluation's, and whether a policy's failures are
the poorly covered starts (issue 22's "measured explanation of the gap").

    third_party/venv/bin/python scripts/analysis/start_coverage.py DATASET EVAL_JSON [EVAL_JSON ...]

For each evaluation episode (its reset seed from the eval file), the start state is the first
observation's object block: every stick's xy, its yaw as (cos 2θ, sin 2θ) (a stick is symmetric
under a half turn) and its goal's xy, each feature divided by its std over the demos. Prints the
distance to the nearest demo start, and the success rate by tercile of that distance.
"""

import json
import sys

import numpy as np

import wiresort


def start_features(obs: np.ndarray, fields: dict, n: int) -> np.ndarray:
    out = []
    for i in range(n):
        a, _ = fields[f"stick{i}_pos"]
        q0, _ = fields[f"stick{i}_quat"]
        g0, _ = fields[f"stick{i}_goal"]
        w, x, y, z = obs[..., q0], obs[..., q0 + 1], obs[..., q0 + 2], obs[..., q0 + 3]
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        out += [obs[..., a], obs[..., a + 1], np.cos(2 * yaw), np.sin(2 * yaw), obs[..., g0], obs[..., g0 + 1]]
    return np.stack(out, -1)


def main():
    dataset, evals = sys.argv[1], sys.argv[2:]
    meta, demos = wiresort.read_dataset(dataset)
    cfg = meta["env_config"]
    n = cfg["sticks"]
    fields = {f["name"]: (f["start"], f["end"]) for f in meta["obs_layout"]["fields"]}
    demo_starts = start_features(np.stack([d["obs"][0] for d in demos]), fields, n)
    scale = demo_starts.std(0) + 1e-9
    env = wiresort.WireSortEnv(config=cfg)
    dist, success = [], []
    for path in evals:
        for ep in json.load(open(path))["per_episode"]:
            obs, _ = env.reset(seed=ep["seed"])
            f = start_features(obs, fields, n)
            dist.append(np.min(np.linalg.norm((demo_starts - f) / scale, axis=1)))
            success.append(ep["success"])
    dist, success = np.array(dist), np.array(success)
    within = np.min(
        [np.linalg.norm((demo_starts - demo_starts[i]) / scale, axis=1)[np.arange(len(demos)) != i].min()
         for i in range(len(demos))]
    ) if len(demos) > 1 else float("nan")
    print(f"{dataset}: {len(demos)} demos; {len(dist)} evaluation starts, success {success.mean():.1%}")
    print(f"nearest demo start: mean {dist.mean():.3f}, median {np.median(dist):.3f} (std units; closest demo pair {within:.3f})")
    edges = np.quantile(dist, [0, 1 / 3, 2 / 3, 1])
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (dist >= lo) & (dist <= hi)
        print(f"  distance {lo:.3f}–{hi:.3f}: success {success[m].mean():.1%} of {m.sum()}")
    fail = ~success
    if fail.any() and success.any():
        print(f"mean distance: failures {dist[fail].mean():.3f}, successes {dist[success].mean():.3f}")


if __name__ == "__main__":
    main()
