"""Demonstration folders in Python: `virl.demos.load` reads what `virl demos` writes, in the
environments' observation layout; a damaged folder is an error naming the file."""

import json
import pathlib
import subprocess

import numpy as np
import pytest

import virl


@pytest.fixture(scope="module")
def onion_demos(virl_bin, tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("demos") / "onion"
    subprocess.run([str(virl_bin), "demos", "--task", "onion", "--episodes", "2", "--seed", "0", "--out", str(out)],
                   check=True, capture_output=True)
    return out


def test_load_gives_trajectories_in_the_observation_layout(onion_demos):
    task, offset, trajectories = virl.demos.load(onion_demos)
    assert task == "onion" and offset.shape == (3,) and np.linalg.norm(offset) < 0.15
    assert trajectories, "an unfilled folder still has runs of perceived steps"
    space = virl.VirlEnv("onion").observation_space
    steps = 0
    for t in trajectories:
        assert t.obs.shape == (len(t.acts) + 1, 12) and t.acts.shape[1] == 3
        assert t.obs.dtype == np.float64 and t.acts.dtype == np.float64
        assert all(o in space for o in t.obs)
        # The action is the perceived hand's change (the calibration moves both ends alike).
        np.testing.assert_allclose(t.obs[1:, :3] - t.obs[:-1, :3], t.acts, atol=1e-12)
        labels = t.obs[:, 7:10]
        assert (labels.sum(axis=1) == 1).all()
        steps += len(t.acts)
    # The files' own perceived actions, where each trajectory says it starts.
    first = trajectories[0]
    record = json.loads((onion_demos / first.file).read_text())
    np.testing.assert_array_equal(first.acts[0], record["steps"][first.start]["a"])
    raw = virl.demos.load(onion_demos, calibrate=False)[2][0]
    np.testing.assert_allclose(first.obs[:, :3] - raw.obs[:, :3], np.broadcast_to(offset, raw.obs[:, :3].shape), atol=1e-12)
    assert steps > 100


def test_a_damaged_folder_is_an_error_naming_the_file(onion_demos, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in onion_demos.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    episode = sorted(bad.glob("episode_*.json"))[0]
    episode.write_text(episode.read_text()[:-200])
    with pytest.raises(ValueError, match=episode.name):
        virl.demos.load(bad)
    with pytest.raises(ValueError, match="index.json"):
        virl.demos.load(tmp_path / "missing")


def test_a_recorded_folder_reproduces_bit_for_bit(onion_demos, tmp_path):
    r = virl.demos.reproduce(onion_demos)
    assert (r["episodes"], r["reproduced"], r["differences"], r["skipped"]) == (2, 2, [], [])
    with pytest.raises(ValueError, match="index.json"):
        virl.demos.reproduce(tmp_path / "missing")
