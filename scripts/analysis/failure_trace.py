"""The policy's action beside the expert's, for the same states, in a checkpoint's failed
evaluation episodes: where the rollouts leave what the demonstrations show.

    third_party/venv/bin/python scripts/analysis/failure_trace.py RUN_DIR EVAL_JSON [EPISODES] [EVERY]

Replays the first EPISODES (default 3) failed episodes of EVAL_JSON (a `wiresort eval --out`
file of RUN_DIR) with the policy acting and prints, every EVERY (default 25) steps, the grip
site's offset from stick 0, the finger opening, the policy's action and the expert's action and
phase for that state (the expert is stepped alongside but never acts). Stick task only.
"""

import json
import sys

import numpy as np

import wiresort


def main():
    run, eval_json = sys.argv[1], sys.argv[2]
    count = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    every = int(sys.argv[4]) if len(sys.argv) > 4 else 25
    failed = [e for e in json.load(open(eval_json))["per_episode"] if not e["success"]][:count]
    policy = wiresort.Policy(run)
    env = policy.make_env()
    field = {name: slice(a, a + n) for name, a, n in env.obs_fields}
    for ep in failed:
        obs, _ = env.reset(seed=ep["seed"])
        policy.reset(wiresort.policy_seed(ep["seed"]))
        expert = wiresort.Expert(env)
        print(f"episode seed {ep['seed']} (ended in {ep['final_phase']}, {ep['length']} steps)")
        for t in range(ep["length"]):
            action = policy.act(obs)
            expert_action, phase, _ = expert.act(env)
            if t % every == 0:
                offset = obs[field["eef_pos"]] - obs[field["stick0_pos"]]
                print(f"  t {t:3d}  eef−stick {np.round(offset, 3)}  fingers {obs[field['gripper_qpos']][0]:.3f}"
                      f"  policy {np.round(action, 2)}  expert {np.round(expert_action, 2)} ({phase})")
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break


if __name__ == "__main__":
    main()
