"""What the expert's labels look like on a DAgger-aggregated dataset (`collect --dagger
--include`): per round, how often the policy succeeded alone or the expert took over; per
episode, the phase sequence; and how much the labels of near-identical states differ between
the expert's own demos and the policy-driven episodes.

    third_party/venv/bin/python scripts/analysis/dagger_labels.py FILE [--episodes LO HI]

The label-jump measure: for up to 2,500 sampled states of each group, the nearest state of
another episode of the same group in z-scored (eef_pos, eef_site_quat, gripper_qpos,
stick0_pos, stick0_quat) and the L∞ difference of the two labels' six arm values. Stick task,
N = 1 field names.
"""

import argparse
import collections
import json

import h5py
import numpy as np

KEYS = ["eef_pos", "eef_site_quat", "gripper_qpos", "stick0_pos", "stick0_quat"]


def ordered(f):
    return sorted(f["data"].keys(), key=lambda n: int(n[5:]))


def rounds(f, names):
    start = 0
    for r in json.loads(f["data"].attrs["rounds"]):
        alone = took = failed = 0
        onsets = []
        for n in names[start : start + r["demos"]]:
            g = f["data"][n]
            ok = bool(g.attrs["success"])
            failed += not ok
            if r["policy"] is None or "executed_actions" not in g:
                continue
            same = np.all(g["actions"][:] == g["executed_actions"][:], axis=1)
            t = len(same)
            while t > 0 and same[t - 1]:
                t -= 1
            if t < len(same) - 1:  # a suffix executed the labels: the expert took over at t
                took += 1
                onsets.append(t)
            elif ok:
                alone += 1
        start += r["demos"]
        onset = f"median step {np.median(onsets):.0f}" if onsets else "-"
        print(f"round {r['policy'] or 'expert'}: {r['demos']} episodes, policy alone succeeded {alone}, "
              f"expert took over {took} ({onset}), failed {failed}")


def phases(f, names, lo, hi):
    for n in names[lo:hi]:
        ph = f["data"][n]["phase"][:]
        runs = [(i, int(ph[i])) for i in range(len(ph)) if i == 0 or ph[i] != ph[i - 1]]
        print(n, "success" if f["data"][n].attrs["success"] else "failed", len(ph),
              dict(sorted(collections.Counter(ph.tolist()).items())), "phase changes", runs[:12])


def label_jumps(f, names, n_expert):
    def load(ns):
        xs, ys, es = [], [], []
        for i, n in enumerate(ns):
            g = f["data"][n]
            xs.append(np.concatenate([g["obs"][k][:] for k in KEYS], 1))
            ys.append(g["actions"][:, :6])
            es.append(np.full(len(ys[-1]), i))
        return np.concatenate(xs), np.concatenate(ys), np.concatenate(es)

    rng = np.random.default_rng(0)
    groups = [("expert demos", load(names[:n_expert])), ("policy-driven episodes", load(names[n_expert:]))]
    mu, sd = groups[0][1][0].mean(0), groups[0][1][0].std(0) + 1e-6
    for name, (x, y, e) in groups:
        idx = rng.choice(len(x), min(2500, len(x)), replace=False)
        z = (x - mu) / sd
        d = ((z[idx][:, None, :] - z[None, :, :]) ** 2).sum(-1)
        d[e[idx][:, None] == e[None, :]] = np.inf
        j = d.argmin(1)
        dist = np.sqrt(d[np.arange(len(idx)), j])
        jump = np.abs(y[idx] - y[j]).max(1)
        close = dist < np.quantile(dist, 0.5)
        print(f"{name}: {len(x)} states; label jump to the nearest other-episode state: median {np.median(jump):.3f}, "
              f"closer half {np.median(jump[close]):.3f}, closer half above 0.5: {np.mean(jump[close] > 0.5):.1%}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--episodes", nargs=2, type=int, metavar=("LO", "HI"))
    a = ap.parse_args()
    f = h5py.File(a.file, "r")
    names = ordered(f)
    rounds(f, names)
    if a.episodes:
        phases(f, names, *a.episodes)
    first = json.loads(f["data"].attrs["rounds"])[0]
    if first["policy"] is None and first["demos"] < len(names):
        label_jumps(f, names, first["demos"])


if __name__ == "__main__":
    main()
