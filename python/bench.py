"""Env steps/s of the virl tasks through Python (one env, and the native vector env) against
the same environment stepped in Rust, in one process, one after the other:

    python python/bench.py [--steps N] [--num-envs K] [--threads T] [--json]

Every side takes uniform random actions and resets at each episode's end. The Rust side is
`virl._virl.bench_rust_steps` (the same loop with no Python in it)."""

import argparse
import json
import os
import time

import numpy as np

import virl


def python_single(task, mode, steps, seed=0):
    env = virl.VirlEnv(task, mode=mode)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, (steps, len(low)))
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - start


def python_vector(task, mode, steps, num_envs, threads, seed=0):
    vec = virl.VirlVectorEnv(task, num_envs, mode=mode, threads=threads)
    rng = np.random.default_rng(seed)
    high = vec.single_action_space.high
    rounds = max(1, steps // num_envs)
    actions = rng.uniform(-high, high, (rounds, num_envs, len(high)))
    vec.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        vec.step(a)
    return time.perf_counter() - start, rounds * num_envs


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    out = {"steps": a.steps, "num_envs": a.num_envs, "threads": a.threads, "loadavg": os.getloadavg()[0], "tasks": {}}
    for task, mode in [("onion", "hand"), ("pour", "hand"), ("onion", "arm"), ("pendulum", "hand")]:
        rust = virl._virl.bench_rust_steps(task, a.steps, mode, 0)
        single = python_single(task, mode, a.steps)
        vec_s, vec_n = python_vector(task, mode, a.steps, a.num_envs, a.threads)
        out["tasks"][f"{task}-{mode}" if task != "pendulum" else task] = {
            "rust_steps_per_s": a.steps / rust,
            "python_steps_per_s": a.steps / single,
            "python_vector_steps_per_s": vec_n / vec_s,
            "python_over_rust": rust / single,
        }
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{'task':<12} {'Rust':>10} {'Python':>10} {'vector':>10}  steps/s (Python / Rust)")
        for name, r in out["tasks"].items():
            print(f"{name:<12} {r['rust_steps_per_s']:>10.0f} {r['python_steps_per_s']:>10.0f} "
                  f"{r['python_vector_steps_per_s']:>10.0f}  {r['python_over_rust']:.2f}")
        print(f"(vector: {a.num_envs} copies on {a.threads} thread(s); load average {out['loadavg']:.2f})")


if __name__ == "__main__":
    main()
