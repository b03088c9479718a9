"""The peers' tools on the virl environments: Stable-Baselines3's environment checker on every
task and mode, and SB3's PPO training on the onion task. They need torch, a multi-GB install,
so they form the `ml` tier: `python/test.sh -m ml`."""

import gymnasium as gym
import numpy as np
import pytest

import virl  # noqa: F401
from conftest import ALL_ENVS, env_name

pytestmark = pytest.mark.ml


def needs(module):
    return pytest.importorskip(module, reason="the ml tier needs requirements-ml.txt: python/test.sh -m ml")


@pytest.mark.parametrize("param", ALL_ENVS, ids=env_name)
def test_stable_baselines3_check_env_passes(param):
    needs("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env_id, kwargs = param
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, warn=True, skip_render_check=True)


def test_stable_baselines3_ppo_trains_on_the_onion_task():
    needs("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("virl/OnionSort-v0", n_envs=2, seed=0, env_kwargs={"mode": "hand", "horizon": 100})
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu", verbose=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=1024)
    assert model.num_timesteps >= 1024
    changed = [not bool((a == b.detach()).all()) for a, b in zip(before, model.policy.parameters())]
    assert all(changed), "every parameter tensor moved"
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2, 3) and np.isfinite(action).all()


def test_imitation_airl_runs_on_the_demonstration_files(virl_bin, tmp_path):
    import subprocess

    torch = needs("torch")
    needs("imitation")
    from imitation.algorithms.adversarial.airl import AIRL
    from imitation.rewards.reward_nets import BasicShapedRewardNet
    from imitation.util.networks import RunningNorm
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    demos = tmp_path / "onion"
    subprocess.run([str(virl_bin), "demos", "--task", "onion", "--episodes", "3", "--seed", "0", "--out", str(demos)],
                   check=True, capture_output=True)
    trajectories = virl.demos.to_imitation(demos)
    assert sum(len(t.acts) for t in trajectories) > 300
    venv = make_vec_env("virl/OnionSort-v0", n_envs=2, seed=0, env_kwargs={"mode": "hand", "horizon": 100})
    learner = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu")
    reward_net = BasicShapedRewardNet(venv.observation_space, venv.action_space, normalize_input_layer=RunningNorm)
    before = [p.detach().clone() for p in reward_net.parameters()]
    trainer = AIRL(
        demonstrations=trajectories, demo_batch_size=128, gen_replay_buffer_capacity=512,
        n_disc_updates_per_round=4, venv=venv, gen_algo=learner, reward_net=reward_net,
        allow_variable_horizon=True,
    )
    trainer.train(total_timesteps=1024)
    assert learner.num_timesteps >= 1024
    moved = sum(not torch.equal(a, b) for a, b in zip(before, reward_net.parameters()))
    assert moved > 0, "the discriminator's reward network trained"


def test_rllib_ppo_runs_on_two_env_runners_of_a_local_ray_instance():
    needs("ray")
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "rllib_ppo.py"
    spec = importlib.util.spec_from_file_location("rllib_ppo", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    results = example.train(iterations=2, env_runners=2)  # ray.init() locally, ray.shutdown() after
    assert [r["iteration"] for r in results] == [1, 2]
    assert results[-1]["env_steps_sampled"] >= 800
    assert all(r["healthy_env_runners"] == 2 for r in results)
    import ray

    assert not ray.is_initialized()
