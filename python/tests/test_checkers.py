"""Gymnasium's own environment checker on every task and mode (Stable-Baselines3's is in
test_peers.py, behind the `ml` marker, since it needs torch)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import virl  # noqa: F401  (registers the ids)
from conftest import ALL_ENVS, env_name


@pytest.mark.parametrize("param", ALL_ENVS, ids=env_name)
def test_gymnasium_check_env_passes(param):
    env_id, kwargs = param
    env = gym.make(env_id, **kwargs)
    # The unwrapped env: gym.make's passive checker would otherwise warn about double checking.
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("param", ALL_ENVS, ids=env_name)
def test_a_whole_episode_stays_in_the_spaces(param):
    env_id, kwargs = param
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=11)
    assert obs in env.observation_space
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(env.action_space.low, env.action_space.high))
        steps += 1
        assert obs.dtype == np.float64 and obs in env.observation_space
        assert isinstance(reward, float) and np.isfinite(reward)
        if terminated or truncated:
            break
    assert steps == env.unwrapped._env.horizon()
