"""Times wiresort's environments stepped from Python (the installed `wiresort` package) with
uniform random actions and prints JSON with the keys of `wiresort bench env --json`. Run
through bench/python_env.sh, which puts the Rust numbers beside these."""

import argparse
import json
import time

import numpy as np

import wiresort


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="sticks")
    ap.add_argument("--objects", type=int, default=1)
    ap.add_argument("--steps", type=int, default=3000, help="control steps in all (over every env)")
    ap.add_argument("--envs", type=int, default=1, help="1: WireSortEnv; more: WireSortVectorEnv")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.envs == 1:
        env = wiresort.WireSortEnv(args.task, args.objects)
        env.reset(seed=args.seed)
        actions = rng.uniform(-1, 1, (args.steps, 7)).astype(np.float32)
        t0, c0 = time.perf_counter(), time.process_time()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps, threads = args.steps, 1
    else:
        venv = wiresort.WireSortVectorEnv(args.envs, args.task, args.objects, threads=args.threads)
        venv.reset(seed=args.seed)
        batches = max(1, args.steps // args.envs)
        actions = rng.uniform(-1, 1, (batches, args.envs, 7)).astype(np.float32)
        t0, c0 = time.perf_counter(), time.process_time()
        for a in actions:
            venv.step(a)
        steps, threads = batches * args.envs, venv.native.threads
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(json.dumps({
        "sticks": args.objects, "envs": args.envs, "threads": threads, "steps": steps,
        "wall_seconds": wall, "cpu_seconds": cpu, "steps_per_second": steps / wall,
        "steps_per_cpu_second": steps / cpu, "us_per_substep": 1e6 * cpu / (steps * 25),
    }))


if __name__ == "__main__":
    main()
