"""Shared fixtures: the ids and modes every test runs over, and the `virl` binary the
Python-equals-Rust tests compare with."""

import os
import pathlib
import shutil

import pytest

TASK_IDS = ["virl/OnionSort-v0", "virl/BottlePour-v0"]
MODES = ["hand", "arm"]
# Every registered id with the keyword arguments of each of its modes.
ALL_ENVS = [(i, {"mode": m}) for i in TASK_IDS for m in MODES] + [("virl/Pendulum-v1", {})]


def pytest_configure(config):
    config.addinivalue_line("markers", "ml: needs torch (Stable-Baselines3, imitation, Ray); run with `-m ml`")


def env_name(param):
    env_id, kwargs = param
    return env_id.split("/")[1] + ("-" + kwargs["mode"] if "mode" in kwargs else "")


@pytest.fixture(scope="session")
def virl_bin() -> pathlib.Path:
    """The `virl` command line built by `cargo build` / `cargo test` (VIRL_BIN, else the cargo
    target folder's debug or release build)."""
    if os.environ.get("VIRL_BIN"):
        path = pathlib.Path(os.environ["VIRL_BIN"])
    else:
        root = pathlib.Path(__file__).resolve().parents[2]
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
        candidates = [target / "debug" / "virl", target / "release" / "virl"]
        found = [c for c in candidates if c.is_file()]
        path = max(found, key=lambda c: c.stat().st_mtime) if found else (shutil.which("virl") and pathlib.Path(shutil.which("virl")))
    if not path or not path.is_file():
        pytest.fail("the `virl` binary was not found: build it (cargo build -p virl-agents --bin virl) or set VIRL_BIN")
    return path
