"""A seeded episode stepped through Python equals the same episode stepped by the Rust
command line (`virl trace`), state hash for state hash and observation for observation."""

import json
import subprocess

import numpy as np
import pytest

import virl


@pytest.mark.parametrize("task, mode, seed", [("onion", "hand", 3), ("onion", "arm", 4), ("pour", "hand", 5), ("pour", "arm", 6)])
def test_python_episode_equals_the_rust_one(virl_bin, task, mode, seed):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-0.04, 0.04, (40, 3))
    actions[5] = [0.5, -0.5, 0.0]  # clipped the same way on both sides
    text = ",".join(repr(float(x)) for x in actions.ravel())
    out = subprocess.run(
        [str(virl_bin), "trace", task, "--mode", mode, "--seed", str(seed), "--actions", text, "--json"],
        capture_output=True, text=True, check=True,
    )
    rust = json.loads(out.stdout)
    env = virl.VirlEnv(task, mode=mode)
    obs, info = env.reset(seed=seed)
    assert str(info["state_hash"]) == rust["reset_state_hash"]
    np.testing.assert_array_equal(obs, rust["reset_obs"])
    for k, a in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(a)
        assert str(info["state_hash"]) == rust["state_hashes"][k], f"step {k + 1}"
        np.testing.assert_array_equal(obs, rust["obs"][k])
        assert reward == rust["rewards"][k] and terminated == rust["terminated"][k] and truncated == rust["truncated"][k]


def test_python_pendulum_equals_the_rust_trace(virl_bin):
    torques = [2.0, -1.5, 0.3, 3.0, -2.5] * 8
    env = virl.VirlEnv("pendulum")
    obs, _ = env.reset(seed=0)
    theta = float(np.arctan2(obs[1], obs[0]))
    out = subprocess.run(
        [str(virl_bin), "trace", "pendulum", "--state", f"{theta!r},{float(obs[2])!r}", "--actions", ",".join(map(str, torques)), "--json"],
        capture_output=True, text=True, check=True,
    )
    rust = json.loads(out.stdout)
    for k, u in enumerate(torques):
        obs, reward, *_ = env.step(np.array([u]))
        np.testing.assert_allclose(obs, rust["obs"][k], rtol=0, atol=1e-12)
        assert abs(reward - rust["rewards"][k]) < 1e-12
