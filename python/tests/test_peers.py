"""The peers' tools on the virl environments: Stable-Baselines3's environment checker on every
task and mode, and SB3's PPO training on the onion task. They need torch, a multi-GB install,
so they form the `ml` tier: `python/test.sh -m ml`."""

import gymnasium as gym
import numpy as np
import pytest

import virl  # noqa: F401
from conftest import ALL_ENVS, env_name

pytestmark = pytest.mark.ml

sb3 = pytest.importorskip("stable_baselines3", reason="the ml tier needs requirements-ml.txt (python/test.sh -m ml)")


@pytest.mark.parametrize("param", ALL_ENVS, ids=env_name)
def test_stable_baselines3_check_env_passes(param):
    from stable_baselines3.common.env_checker import check_env

    env_id, kwargs = param
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, warn=True, skip_render_check=True)


def test_stable_baselines3_ppo_trains_on_the_onion_task():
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
