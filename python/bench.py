"""Env steps/s of the virl tasks through Python (one env, and the native vector env) against
the same environments stepped in Rust (one env, and `VecEnv`), in one process, one after the
other:

    python python/bench.py [--steps N] [--num-envs K] [--threads T] [--json]

Both sides step the same episodes: the same seeds and the same uniform random actions (drawn
once in Python), resetting at each episode's end; the last state hashes must agree. The Rust
side is `virl._virl.bench_rust_steps` / `bench_rust_vector_steps` (the same loops with no
Python in them)."""

import argparse
import json
import os
import time

import numpy as np

import virl


def python_single(task, mode, actions, seed=0):
    env = virl.VirlEnv(task, mode=mode)
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - start, int(env.state_hash())


def python_vector(task, mode, actions, threads, seed=0):
    vec = virl.VirlVectorEnv(task, actions.shape[1], mode=mode, threads=threads)
    vec.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, _, _, infos = vec.step(a)
    return time.perf_counter() - start, [int(h) for h in infos["state_hash"]]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    out = {"steps": a.steps, "num_envs": a.num_envs, "threads": a.threads, "loadavg": os.getloadavg()[0], "tasks": {}}
    for task, mode in [("onion", "hand"), ("pour", "hand"), ("onion", "arm"), ("pendulum", "hand")]:
        # The same actions and seeds on both sides, so both step the same episodes (checked by
        # the last state hashes).
        rng = np.random.default_rng(0)
        high = virl.VirlEnv(task, mode=mode).action_space.high
        actions = rng.uniform(-high, high, (a.steps, len(high)))
        rounds = rng.uniform(-high, high, (max(1, a.steps // a.num_envs), a.num_envs, len(high)))
        n_vec = rounds.shape[0] * rounds.shape[1]
        rust, rust_hash = virl._virl.bench_rust_steps(task, actions, mode, 0)
        single, py_hash = python_single(task, mode, actions)
        rvec, rvec_hashes = virl._virl.bench_rust_vector_steps(task, rounds, mode, a.threads, 0)
        pvec, pvec_hashes = python_vector(task, mode, rounds, a.threads)
        if rust_hash != py_hash or rvec_hashes != pvec_hashes:
            raise SystemExit(f"{task}-{mode}: the Python and Rust runs ended in different states")
        out["tasks"][f"{task}-{mode}" if task != "pendulum" else task] = {
            "rust_steps_per_s": a.steps / rust,
            "python_steps_per_s": a.steps / single,
            "python_over_rust": rust / single,
            "rust_vector_steps_per_s": n_vec / rvec,
            "python_vector_steps_per_s": n_vec / pvec,
            "python_vector_over_rust_vector": rvec / pvec,
        }
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{'task':<12} {'Rust':>10} {'Python':>10} {'ratio':>6} {'Rust vec':>10} {'Py vec':>10} {'ratio':>6}  steps/s")
        for name, r in out["tasks"].items():
            print(f"{name:<12} {r['rust_steps_per_s']:>10.0f} {r['python_steps_per_s']:>10.0f} "
                  f"{r['python_over_rust']:>6.2f} {r['rust_vector_steps_per_s']:>10.0f} "
                  f"{r['python_vector_steps_per_s']:>10.0f} {r['python_vector_over_rust_vector']:>6.2f}")
        print(f"(vector: {a.num_envs} copies on {a.threads} thread(s); load average {out['loadavg']:.2f})")


if __name__ == "__main__":
    main()
