"""Runs action sequences through robosuite 1.5.2 `Lift` (Panda, OSC_POSE, initialization_noise=None)
and through `wiresort env rollout --no-init-noise` from the same home posture, and reports per
sequence the maximum grip-site position error and hand orientation error over the sequence.

Sequences: the six recorded in crates/sim/tests/data/robosuite-lift-osc (their actions), plus
random walks generated here (`--random N`). `--record DIR` also writes robosuite's trajectories in
the reference format (NAME.actions.csv, NAME.robosuite.csv). Run through bench/robosuite_match.sh."""

import argparse
import os
import subprocess
import tempfile

import numpy as np
import robosuite as suite

REF = "crates/sim/tests/data/robosuite-lift-osc"
NAMES = ["sine_x", "sine_y", "sine_z", "sine_yaw", "sine_roll_pitch", "random_walk_grip"]
HEADER = "eef_x,eef_y,eef_z,eef_qx,eef_qy,eef_qz,eef_qw,q0,q1,q2,q3,q4,q5,q6,finger_l,finger_r"


def robosuite_rollout(actions):
    env = suite.make("Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=False,
                     use_camera_obs=False, initialization_noise=None, horizon=len(actions) + 10)
    obs = env.reset()
    rows = []
    def record(o):
        rows.append(np.concatenate([o["robot0_eef_pos"], o["robot0_eef_quat"], o["robot0_joint_pos"],
                                    o["robot0_gripper_qpos"]]))
    record(obs)
    for a in actions:
        obs, _, _, _ = env.step(a)
        record(obs)
    return np.array(rows)


def wiresort_rollout(binary, actions, tmp):
    a_path, o_path = os.path.join(tmp, "a.csv"), os.path.join(tmp, "o.csv")
    np.savetxt(a_path, actions, delimiter=",", header="dx,dy,dz,droll,dpitch,dyaw,grip", comments="")
    subprocess.run([binary, "env", "rollout", "--sticks", "1", "--no-init-noise", "--seed", "0",
                    "--actions", a_path, "--out", o_path], check=True, capture_output=True)
    with open(o_path) as f:
        cols = f.readline().strip().split(",")
    data = np.loadtxt(o_path, delimiter=",", skiprows=1)
    pos = data[:, [cols.index(f"eef_pos[{k}]") for k in range(3)]]
    quat_wxyz = data[:, [cols.index(f"eef_quat[{k}]") for k in range(4)]]
    return pos, quat_wxyz


def quat_angle(q_xyzw, q_wxyz):
    a = q_xyzw[:, [3, 0, 1, 2]]
    dot = np.abs(np.sum(a * q_wxyz, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(q_wxyz, axis=1)))
    return 2 * np.arccos(np.clip(dot, -1, 1))


def random_walk(seed, n=100):
    rng = np.random.default_rng(seed)
    a = np.zeros((n, 7))
    x = np.zeros(6)
    for t in range(n):
        x = np.clip(0.85 * x + 0.25 * rng.normal(size=6), -1, 1)
        a[t, :6] = x
        a[t, 6] = -1.0 if t < n // 2 else 1.0
    return a


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", default="target/release/wiresort")
    ap.add_argument("--random", type=int, default=2, help="extra random-walk sequences")
    ap.add_argument("--record", default=None, help="write robosuite trajectories here")
    args = ap.parse_args()
    seqs = [(n, np.loadtxt(f"{REF}/{n}.actions.csv", delimiter=",", skiprows=1)) for n in NAMES]
    seqs += [(f"random_walk_{s}", random_walk(s)) for s in range(1, args.random + 1)]
    print("| sequence | steps | max position error (m) | max orientation error (rad) |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, actions in seqs:
            rs = robosuite_rollout(actions)
            pos, quat = wiresort_rollout(args.binary, actions, tmp)
            if args.record:
                os.makedirs(args.record, exist_ok=True)
                np.savetxt(f"{args.record}/{name}.actions.csv", actions, delimiter=",", fmt="%.6f",
                           header="dx,dy,dz,droll,dpitch,dyaw,grip", comments="")
                np.savetxt(f"{args.record}/{name}.robosuite.csv", rs, delimiter=",", fmt="%.6f",
                           header=HEADER, comments="")
            dp = np.linalg.norm(pos - rs[:, :3], axis=1).max()
            dq = quat_angle(rs[:, 3:7], quat).max()
            print(f"| {name} | {len(actions)} | {dp:.2e} | {dq:.2e} |")


if __name__ == "__main__":
    main()
