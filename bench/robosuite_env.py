"""Times robosuite 1.5.2 `Lift` (Panda, default BASIC controller = OSC_POSE, no renderer, no
cameras) with uniform random actions and prints JSON with the same keys as
`wiresort bench env --json`. Run through bench/robosuite_env.sh."""

import argparse
import json
import time

import numpy as np
import robosuite as suite


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env = suite.make(
        "Lift",
        robots="Panda",
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        reward_shaping=True,
        horizon=500,
        control_freq=20,
    )
    rng = np.random.default_rng(args.seed)
    low, high = env.action_spec
    env.reset()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(args.steps):
        _, _, done, _ = env.step(rng.uniform(low, high))
        if done:
            env.reset()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    substeps = int(env.control_timestep / env.model_timestep)
    print(json.dumps({
        "steps": args.steps,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "steps_per_second": args.steps / wall,
        "steps_per_cpu_second": args.steps / cpu,
        "us_per_substep": cpu * 1e6 / (args.steps * substeps),
    }))


if __name__ == "__main__":
    main()
