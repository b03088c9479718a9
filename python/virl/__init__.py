"""virl: the virl gym's tasks as Gymnasium environments, simulated in Rust.

    import gymnasium as gym
    import virl  # registers the ids below

    env = gym.make("virl/OnionSort-v0", mode="hand")
    vec = gym.make_vec("virl/OnionSort-v0", num_envs=8, vectorization_mode="vector_entry_point")

Ids: `virl/OnionSort-v0` (onion sorting, Sawyer), `virl/BottlePour-v0` (bottle pouring, LBR iisy),
both with `mode="hand"` or `"arm"` and any scene setting as a keyword (`conveyor__speed=0.08` or
`**{"conveyor.speed": 0.08}`), and `virl/Pendulum-v1` (Gymnasium's Pendulum-v1, ported).
"""

import gymnasium as _gym

from . import _virl
from . import demos
from .envs import TASK_OF_ID, VirlEnv, VirlVectorEnv

__all__ = ["VirlEnv", "VirlVectorEnv", "TASK_OF_ID", "demos", "register_envs"]


def register_envs() -> None:
    """Registers the virl ids with Gymnasium (done on import; calling it again is harmless)."""
    for env_id, task in TASK_OF_ID.items():
        if env_id in _gym.registry:
            continue
        _gym.register(
            id=env_id,
            entry_point="virl.envs:make_env",
            vector_entry_point="virl.envs:make_vector_env",
            kwargs={"task": task},
            # The Rust environments end episodes by truncation at their own horizon.
            max_episode_steps=None,
            disable_env_checker=False,
        )


register_envs()
