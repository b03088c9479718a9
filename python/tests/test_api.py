"""The Gymnasium conventions of the bindings: spaces, dtypes, seeding, errors, the vector env."""

import gymnasium as gym
import numpy as np
import pytest

import virl  # noqa: F401
from conftest import ALL_ENVS, TASK_IDS, env_name


def test_spaces_carry_the_rust_names_and_bounds():
    env = gym.make("virl/OnionSort-v0").unwrapped
    assert env.observation_names[:4] == ["ee_x", "ee_y", "ee_z", "obj_present"]
    assert len(env.observation_names) == 12 and env.observation_space.shape == (12,)
    assert env.action_names == ["dx", "dy", "dz"]
    assert env.action_space.dtype == np.float64
    np.testing.assert_array_equal(env.action_space.low, [-0.1] * 3)
    np.testing.assert_array_equal(env.action_space.high, [0.1] * 3)
    pend = gym.make("virl/Pendulum-v1").unwrapped
    np.testing.assert_array_equal(pend.observation_space.high, [1.0, 1.0, 8.0])
    np.testing.assert_array_equal(pend.action_space.high, [2.0])


@pytest.mark.parametrize("param", ALL_ENVS, ids=env_name)
def test_same_seed_same_episode_other_seed_other_scene(param):
    env_id, kwargs = param

    def run(seed):
        env = gym.make(env_id, **kwargs)
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(5)
        hashes = [info["state_hash"]]
        for _ in range(15):
            obs, r, te, tr, info = env.step(rng.uniform(env.action_space.low, env.action_space.high))
            hashes.append(info.get("state_hash", hash(obs.tobytes())))
        return hashes, obs

    (h1, o1), (h2, o2), (h3, _) = run(7), run(7), run(8)
    assert h1 == h2 and np.array_equal(o1, o2)
    assert h1[0] != h3[0] and h1[-1] != h3[-1]


def test_reset_info_and_step_info_have_the_rust_fields():
    env = gym.make("virl/BottlePour-v0")
    _, info = env.reset(seed=1)
    assert set(info) == {"episode_seed", "state_hash"} and isinstance(info["state_hash"], np.uint64)
    _, _, _, _, info = env.step(np.zeros(3))
    for key in ["success", "events", "state_hash", "regions", "dealt_with", "objects", "routine", "sim_time"]:
        assert key in info, key
    assert info["success"] is False and info["objects"] >= 1
    assert info["routine"] == "free" and info["routine_steps"] == 0


def test_gymnasiums_own_vector_env_batches_the_infos():
    # SyncVectorEnv batches each info key into an array: the 64-bit hashes need uint64.
    vec = gym.make_vec("virl/OnionSort-v0", num_envs=2, vectorization_mode="sync")
    _, infos = vec.reset(seed=3)
    assert infos["state_hash"].dtype == np.uint64
    singles = [virl.VirlEnv("onion") for _ in range(2)]
    assert list(infos["state_hash"]) == [s.reset(seed=3 + i)[1]["state_hash"] for i, s in enumerate(singles)]
    for _ in range(3):
        _, _, _, _, infos = vec.step(np.zeros((2, 3)))
    assert infos["routine"].tolist() == ["free", "free"] and infos["state_hash"].dtype == np.uint64


@pytest.mark.parametrize(
    "action, words",
    [
        (np.array([np.nan, 0.0, 0.0]), ["component 0", "finite"]),
        (np.array([0.0, np.inf, 0.0]), ["component 1", "finite"]),
        (np.zeros(4), ["shape (4,)", "(3,)"]),
        (np.zeros((1, 3)), ["shape (1, 3)"]),
    ],
)
def test_bad_actions_raise_value_error_with_the_rust_message(action, words):
    env = gym.make("virl/OnionSort-v0").unwrapped
    env.reset(seed=0)
    before = env.state_hash()
    with pytest.raises(ValueError) as e:
        env.step(action)
    for w in words:
        assert w in str(e.value)
    assert env.state_hash() == before  # a rejected action changes nothing


def test_step_before_reset_and_after_the_end_are_errors():
    env = virl.VirlEnv("onion")
    with pytest.raises(ValueError, match="before reset"):
        env.step(np.zeros(3))
    env = virl.VirlEnv("onion", horizon=2)
    env.reset(seed=0)
    env.step(np.zeros(3))
    assert env.step(np.zeros(3))[3] is True
    with pytest.raises(ValueError, match="ended"):
        env.step(np.zeros(3))


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"mode": "foot"}, ["unknown mode 'foot'", "hand, arm"]),
        ({"conveyor__speed": 9.0}, ["conveyor.speed", "out of range"]),
        ({"no_such.key": 1.0}, ["no_such.key"]),
        ({"conveyor.speed": "fast"}, ["conveyor.speed", "expected a number"]),
        ({"horizon": 0}, ["horizon 0"]),
    ],
)
def test_bad_settings_raise_value_error_naming_them(kwargs, words):
    with pytest.raises(ValueError) as e:
        gym.make("virl/OnionSort-v0", **kwargs)
    for w in words:
        assert w in str(e.value)


def test_arm_settle_makes_an_arm_step_last_until_the_arm_got_there():
    plain = virl.VirlEnv("onion", mode="arm")
    settled = virl.VirlEnv("onion", mode="arm", arm_settle=10)
    for e in (plain, settled):
        e.reset(seed=0)
    # 14 cm in one step is more than the Sawyer's joints do in 100 ms.
    _, _, _, _, p = plain.step(np.array([0.1, -0.1, 0.0]))
    _, _, _, _, s = settled.step(np.array([0.1, -0.1, 0.0]))
    assert abs(p["sim_time"] - 0.1) < 1e-6
    assert 0.105 < s["sim_time"] <= 1.1 + 1e-6
    with pytest.raises(ValueError, match="arm_settle 3: applies to mode 'arm' only"):
        virl.VirlEnv("onion", mode="hand", arm_settle=3)
    with pytest.raises(ValueError, match="arm_settle 101: must be at most 100"):
        virl.VirlEnv("onion", mode="arm", arm_settle=101)
    vec = virl.VirlVectorEnv("onion", 2, mode="arm", arm_settle=10)
    vec.reset(seed=0)
    vec.step(np.array([[0.1, -0.1, 0.0], [0.0, 0.0, 0.0]]))


def test_an_unknown_task_lists_the_tasks():
    with pytest.raises(ValueError, match="unknown task 'juggle' \\(tasks: onion, pour, pendulum\\)"):
        virl.VirlEnv("juggle")


def test_scene_settings_change_the_scene():
    slow = virl.VirlEnv("onion", conveyor__speed=0.0)
    fast = virl.VirlEnv("onion", **{"conveyor.speed": 0.2})
    a, _ = slow.reset(seed=3)
    b, _ = fast.reset(seed=3)
    for _ in range(20):
        a, *_ = slow.step(np.zeros(3))
        b, *_ = fast.step(np.zeros(3))
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("env_id", TASK_IDS + ["virl/Pendulum-v1"])
def test_vector_env_copies_equal_single_envs_seeded_seed_plus_i(env_id):
    n = 3
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, infos = vec.reset(seed=40)
    singles = [gym.make(env_id) for _ in range(n)]
    first = [s.reset(seed=40 + i) for i, s in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack([o for o, _ in first]))
    if "state_hash" in first[0][1]:
        assert list(infos["state_hash"]) == [i["state_hash"] for _, i in first]
    rng = np.random.default_rng(1)
    for _ in range(10):
        high = vec.single_action_space.high
        actions = rng.uniform(-0.5 * high, 0.5 * high, vec.action_space.shape)
        obs, rewards, te, tr, infos = vec.step(actions)
        expected = [s.step(actions[i]) for i, s in enumerate(singles)]
        np.testing.assert_array_equal(obs, np.stack([e[0] for e in expected]))
        np.testing.assert_array_equal(rewards, [e[1] for e in expected])
        assert obs.dtype == np.float64 and rewards.dtype == np.float64 and te.dtype == bool


def test_vector_env_autoresets_on_the_next_step_and_ignores_that_action():
    vec = virl.VirlVectorEnv("onion", 2, horizon=3)
    vec.reset(seed=0)
    for k in range(3):
        _, _, te, tr, infos = vec.step(np.zeros((2, 3)))
    assert tr.all() and not infos["autoreset"].any()
    obs, rewards, te, tr, infos = vec.step(np.full((2, 3), 0.1))
    assert infos["autoreset"].all() and not tr.any() and (rewards == 0).all()
    fresh = virl.VirlEnv("onion", horizon=3)
    fresh.reset(seed=0)
    for _ in range(3):
        fresh.step(np.zeros(3))
    # The copy continues its seed stream, as a single env's reset(seed=None) does.
    np.testing.assert_array_equal(obs[0], fresh.reset()[0])


def test_vector_env_is_the_same_for_any_thread_count():
    def run(threads):
        vec = virl.VirlVectorEnv("pour", 4, threads=threads)
        vec.reset(seed=9)
        rng = np.random.default_rng(2)
        for _ in range(8):
            obs, _, _, _, infos = vec.step(rng.uniform(-0.05, 0.05, (4, 3)))
        return obs, list(infos["state_hash"])

    o1, h1 = run(1)
    o2, h2 = run(2)
    assert h1 == h2 and np.array_equal(o1, o2)


def test_vector_env_rejects_bad_shapes_and_sizes():
    vec = virl.VirlVectorEnv("onion", 2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        vec.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="environment 1: action component 2"):
        vec.step(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.nan]]))
    with pytest.raises(ValueError, match="num_envs 0"):
        virl.VirlVectorEnv("onion", 0)
