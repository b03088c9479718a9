"""RLlib's PPO (new API stack) on a virl task, with the rollouts on Ray env runners.

    python python/examples/rllib_ppo.py                          # a local Ray instance on this machine
    python python/examples/rllib_ppo.py --address auto           # the Ray cluster this machine joined
    python python/examples/rllib_ppo.py --address ray://HEAD:10001 --env-runners 16

Every runner steps its own copy of the environment in Rust (`virl` must be installed where the
runners run: `pip install ./python` on each node, or a runtime environment). Prints one line per
iteration and the last result's counters as JSON.
"""

from __future__ import annotations

import argparse
import json


def make_env(env_config):
    import virl  # imported in each runner's process

    env_config = dict(env_config)
    return virl.VirlEnv(env_config.pop("task", "onion"), **env_config)


def train(iterations=2, env_runners=2, address=None, task="onion", mode="hand", horizon=100, seed=0):
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    if address is None:
        ray.init(num_cpus=env_runners + 1, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        register_env("virl", make_env)
        config = (
            PPOConfig()
            .environment("virl", env_config={"task": task, "mode": mode, "horizon": horizon})
            .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1, rollout_fragment_length="auto")
            .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=2)
            .debugging(seed=seed)
        )
        algo = config.build_algo()
        results = []
        for i in range(iterations):
            r = algo.train()
            runners = r.get("env_runners", {})
            results.append(
                {
                    "iteration": i + 1,
                    "env_steps_sampled": r.get("num_env_steps_sampled_lifetime", runners.get("num_env_steps_sampled_lifetime")),
                    "episode_return_mean": runners.get("episode_return_mean"),
                    "healthy_env_runners": r.get("num_healthy_workers", algo.env_runner_group.num_healthy_remote_workers()),
                }
            )
            print(json.dumps(results[-1]), flush=True)
        algo.stop()
        return results
    finally:
        ray.shutdown()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--env-runners", type=int, default=2)
    p.add_argument("--address", default=None, help="a Ray cluster (ray.init(address=…)); default: a local instance")
    p.add_argument("--task", default="onion", choices=["onion", "pour", "pendulum"])
    p.add_argument("--mode", default="hand", choices=["hand", "arm"])
    a = p.parse_args()
    train(a.iterations, a.env_runners, a.address, a.task, a.mode)


if __name__ == "__main__":
    main()
