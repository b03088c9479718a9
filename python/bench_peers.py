"""Timesteps/s of the peers' learners on the virl onion task (hand mode) against ours, on the
same work, one after the other, each on one thread (torch.set_num_threads(1); `--threads 1`):

- PPO with SB3's defaults on the environment's ground-truth reward: Stable-Baselines3 on
  `virl/OnionSort-v0` through Python, against `virl train ppo --task onion`;
- AIRL from the same demonstration folder (`virl demos`, onion, subject 1) with the same
  generator settings (PPO, 2048 steps per round, minibatches of 256, 5 epochs, lr 1e-4,
  clip 0.1; 16 discriminator updates of 512 per round; 64-64 reward and potential networks):
  imitation's AIRL on `virl.demos.to_imitation`, against `virl train airl --task onion`
  (which also clones its start and scores validation episodes: its wall time includes them).

    python python/bench_peers.py [--timesteps N] [--episodes K] [--json]

Needs the `ml` tier's environment (python/requirements-ml.txt) and the `virl` binary (VIRL_BIN
or the cargo target folder's release build)."""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import tempfile
import time


def virl_bin() -> str:
    if os.environ.get("VIRL_BIN"):
        return os.environ["VIRL_BIN"]
    root = pathlib.Path(__file__).resolve().parents[1]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    for c in [target / "release" / "virl", target / "debug" / "virl"]:
        if c.is_file():
            return str(c)
    raise SystemExit("the virl binary was not found: cargo build --release, or set VIRL_BIN")


def run_json(args):
    start = time.perf_counter()
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout), time.perf_counter() - start


def sb3_ppo(timesteps, seed=0):
    import gymnasium as gym
    from stable_baselines3 import PPO

    import virl  # noqa: F401

    env = gym.make("virl/OnionSort-v0", mode="hand")
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    return model.num_timesteps / (time.perf_counter() - start)


def imitation_airl(demos, timesteps, seed=0):
    import gymnasium as gym
    from imitation.algorithms.adversarial.airl import AIRL
    from imitation.rewards.reward_nets import BasicShapedRewardNet
    from imitation.util.networks import RunningNorm
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    import virl

    venv = DummyVecEnv([lambda: gym.make("virl/OnionSort-v0", mode="hand")])
    venv.seed(seed)
    learner = PPO("MlpPolicy", venv, n_steps=2048, batch_size=256, n_epochs=5, learning_rate=1e-4, clip_range=0.1,
                  seed=seed, device="cpu")
    reward_net = BasicShapedRewardNet(venv.observation_space, venv.action_space, reward_hid_sizes=(64, 64),
                                      potential_hid_sizes=(64, 64), normalize_input_layer=RunningNorm)
    import tempfile

    from imitation.util import logger as imitation_logger

    quiet = imitation_logger.configure(folder=tempfile.mkdtemp(), format_strs=[])
    trainer = AIRL(demonstrations=virl.demos.to_imitation(demos), demo_batch_size=512, custom_logger=quiet,
                   gen_replay_buffer_capacity=2048, n_disc_updates_per_round=16, venv=venv, gen_algo=learner,
                   reward_net=reward_net, allow_variable_horizon=True)
    start = time.perf_counter()
    trainer.train(total_timesteps=timesteps)
    return learner.num_timesteps / (time.perf_counter() - start)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=20480)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    import torch

    torch.set_num_threads(1)
    exe = virl_bin()
    out = {"timesteps": a.timesteps, "threads": 1, "loadavg_start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as tmp:
        demos = pathlib.Path(tmp) / "onion"
        subprocess.run([exe, "demos", "--task", "onion", "--episodes", str(a.episodes), "--seed", "100", "--out", str(demos)],
                       check=True, capture_output=True)
        ours, wall = run_json([exe, "train", "ppo", "--task", "onion", "--timesteps", str(a.timesteps), "--threads", "1",
                               "--out", f"{tmp}/ppo", "--json"])
        out["ppo"] = {"virl": ours["timesteps_per_second"], "virl_wall": a.timesteps / wall, "sb3": sb3_ppo(a.timesteps)}
        cfg = pathlib.Path(tmp) / "airl.json"
        cfg.write_text(json.dumps({"horizon": 300}))
        ours, wall = run_json([exe, "train", "airl", "--task", "onion", "--demos", str(demos), "--timesteps",
                               str(a.timesteps), "--threads", "1", "--out", f"{tmp}/airl", "--config", str(cfg), "--json"])
        out["airl"] = {"virl": ours["timesteps_per_second"], "virl_wall": a.timesteps / wall,
                       "imitation": imitation_airl(demos, a.timesteps)}
    for k in ("ppo", "airl"):
        peer = out[k].get("sb3", out[k].get("imitation"))
        out[k]["ratio"] = out[k]["virl"] / peer
        out[k]["ratio_wall"] = out[k]["virl_wall"] / peer
    out["loadavg_end"] = os.getloadavg()[0]
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"PPO  timesteps/s: virl {out['ppo']['virl']:.0f} (whole command {out['ppo']['virl_wall']:.0f}), "
              f"SB3 {out['ppo']['sb3']:.0f}: {out['ppo']['ratio']:.1f}x")
        print(f"AIRL timesteps/s: virl {out['airl']['virl']:.0f} (whole command {out['airl']['virl_wall']:.0f}), "
              f"imitation {out['airl']['imitation']:.0f}: {out['airl']['ratio']:.1f}x")
        print(f"(one thread each; load average {out['loadavg_start']:.2f} at the start, {out['loadavg_end']:.2f} at the end)")


if __name__ == "__main__":
    main()
