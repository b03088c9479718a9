"""Gymnasium environments over the Rust gym (`virl._virl`).

Nothing here simulates: every step, rule, reward and seed stream is the Rust environment's.
This module only converts between Gymnasium's types and the Rust calls.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _virl

# The Gymnasium ids and the Rust task each one runs.
TASK_OF_ID = {
    "virl/OnionSort-v0": "onion",
    "virl/BottlePour-v0": "pour",
    "virl/Pendulum-v1": "pendulum",
}


def scene_settings(kwargs: dict[str, Any]) -> dict[str, float]:
    """Scene keys as the Rust spec names them (`conveyor.speed`); `conveyor__speed` is accepted
    too, since a dotted name cannot be a Python keyword argument."""
    out = {}
    for key, value in kwargs.items():
        name = key.replace("__", ".")
        try:
            out[name] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"scene setting '{name}': expected a number, got {value!r}") from None
    return out


def _box(triple) -> tuple[spaces.Box, list[str]]:
    low, high, names = triple
    box = spaces.Box(np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64), dtype=np.float64)
    return box, list(names)


def _action_array(action, shape) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}; the action space's shape is {shape}")
    return np.ascontiguousarray(a)


def _info(info: dict) -> dict:
    """The Rust info with types that Gymnasium's vector wrappers can batch: the 64-bit hashes
    and seeds as `numpy.uint64` (a Python int above 2**63 overflows their int64 arrays), and the
    routine as a name (`free`, `inspecting`, `tilting`, `pouring`, `untilting`) with its steps
    done in `routine_steps`."""
    for key in ("state_hash", "episode_seed"):
        if key in info and info[key] is not None:
            info[key] = np.uint64(info[key])
    routine = info.get("routine")
    if isinstance(routine, dict):
        ((name, steps),) = routine.items()
        info["routine"], info["routine_steps"] = name, int(steps)
    elif routine is not None:
        info["routine_steps"] = 0
    return info


class VirlEnv(gym.Env):
    """One virl task (`onion`, `pour` in `hand` or `arm` mode, or `pendulum`).

    `observation_names` and `action_names` give each component's name, as in the Rust spaces.
    `info` after `reset` has `episode_seed` and `state_hash` (`numpy.uint64`); after `step`,
    everything of the Rust `StepInfo` (`success`, `events`, `state_hash`, `regions`,
    `routine` and `routine_steps`, …). `arm_settle` (arm mode): a step lasts up to that many
    control periods more while the arm is not yet where it was sent (`info["sim_time"]` shows
    the time taken)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: str,
        mode: str = "hand",
        horizon: int | None = None,
        early_termination: bool = False,
        render_mode: str | None = None,
        arm_settle: int = 0,
        **settings: Any,
    ):
        if render_mode is not None:
            # A TypeError, as from a constructor without the argument: tools that try a render
            # mode first (SB3's make_vec_env asks for "rgb_array") then retry without one.
            raise TypeError(
                f"render_mode {render_mode!r}: virl renders to Rerun recordings with the `virl` command line, not here"
            )
        self.task = task
        self.mode = mode
        self._env = _virl.Env(task, mode, scene_settings(settings), horizon, early_termination, arm_settle)
        self.observation_space, self.observation_names = _box(self._env.observation_space())
        self.action_space, self.action_names = _box(self._env.action_space())
        self.spec_horizon = self._env.horizon()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported (got {sorted(options)}); pass scene settings to make()")
        if seed is not None and not 0 <= seed < 2**64:
            raise ValueError(f"seed {seed} is out of range (0 to 2**64 - 1)")
        obs, info = self._env.reset(seed)
        return obs, _info(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self._env.step(_action_array(action, self.action_space.shape))
        return obs, float(reward), bool(terminated), bool(truncated), _info(info)

    def state_hash(self) -> int | None:
        """Hash of the full physical state (the Rust environment's)."""
        return self._env.state_hash()


class VirlVectorEnv(VectorEnv):
    """`num_envs` copies of a task stepped together in Rust, without the GIL, on `threads`
    threads; copy `i` is reset with `seed + i`; Gymnasium's next-step autoreset. `infos` holds
    `state_hash` (uint64), `success` and `autoreset`, each with its `_` mask."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        task: str,
        num_envs: int,
        mode: str = "hand",
        horizon: int | None = None,
        early_termination: bool = False,
        threads: int = 1,
        render_mode: str | None = None,
        arm_settle: int = 0,
        **settings: Any,
    ):
        if render_mode is not None:
            raise TypeError(f"render_mode {render_mode!r}: virl does not render from Python")
        self.task = task
        self.mode = mode
        self.num_envs = int(num_envs)
        self._envs = _virl.VecEnv(
            task, self.num_envs, mode, scene_settings(settings), horizon, early_termination, threads, arm_settle
        )
        self.single_observation_space, self.observation_names = _box(self._envs.observation_space())
        self.single_action_space, self.action_names = _box(self._envs.action_space())
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def _infos(self, hashes, success=None, autoreset=None):
        mask = np.ones(self.num_envs, dtype=bool)
        infos = {"state_hash": hashes, "_state_hash": mask}
        if success is not None:
            infos.update(success=success, _success=mask.copy(), autoreset=autoreset, _autoreset=mask.copy())
        return infos

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if options:
            raise ValueError(f"reset options are not supported (got {sorted(options)})")
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs or any(s != seed[0] + i for i, s in enumerate(seed)):
                raise ValueError("per-copy seeds must be consecutive (copy i is seeded seed + i); pass one int")
            seed = seed[0]
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        obs, hashes = self._envs.reset(seed)
        return obs, self._infos(hashes)

    def step(self, actions):
        a = _action_array(actions, self.action_space.shape)
        obs, rewards, terminated, truncated, autoreset, hashes, success = self._envs.step(a)
        return obs, rewards, terminated, truncated, self._infos(hashes, success, autoreset)


def make_env(task: str, **kwargs) -> VirlEnv:
    """Gymnasium's entry point for the ids of `TASK_OF_ID`."""
    return VirlEnv(task, **kwargs)


def make_vector_env(task: str, num_envs: int = 1, **kwargs) -> VirlVectorEnv:
    """Gymnasium's vector entry point (`gymnasium.make_vec(…, vectorization_mode="vector_entry_point")`)."""
    return VirlVectorEnv(task, num_envs, **kwargs)
