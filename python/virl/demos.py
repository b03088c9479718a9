"""Demonstration folders (written by `virl demos`, filled by `virl infill apply`) for Python
learners. The Rust side reads and validates the folder (an error names the file and field);
this module only wraps the arrays.

Each trajectory is a run of steps that all have a perceived end effector and action (a filled
folder gives one per episode), in the environment's 12-number observation layout, so the
environments' policies can read it: the perceived hand moved to the grasp point by the
perception-only calibration (`calibrate=True`, as `virl train bc` does), the object of
interest, its label, the perceived grip as `held`, and `fill` 0 (perception does not see a
bottle's liquid). Actions are the perceived end effector's change to the next step, m.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from . import _virl


@dataclass(frozen=True)
class DemoTrajectory:
    """One trajectory: `obs` (n + 1, 12), `acts` (n, 3), from `file` starting at step `start`."""

    file: str
    start: int
    obs: np.ndarray
    acts: np.ndarray


def load(folder: str | os.PathLike, calibrate: bool = True) -> tuple[str, np.ndarray, list[DemoTrajectory]]:
    """`(task, ee_offset, trajectories)` of a demonstration folder."""
    task, offset, segments = _virl.load_demos(os.fspath(folder), calibrate)
    return task, np.asarray(offset), [DemoTrajectory(f, s, o, a) for f, s, o, a in segments]


def to_imitation(folder: str | os.PathLike, calibrate: bool = True):
    """The folder's trajectories as `imitation.data.types.Trajectory` objects (non-terminal:
    the episodes end by the horizon), for imitation's algorithms."""
    from imitation.data import types

    _, _, trajectories = load(folder, calibrate)
    return [types.Trajectory(obs=t.obs, acts=t.acts, infos=None, terminal=False) for t in trajectories]


def reproduce(folder: str | os.PathLike) -> dict:
    """Records every simulated episode of the folder again and compares it with its file, bit
    for bit (as `virl demos --reproduce`): `{"episodes", "reproduced", "differences": [{"file",
    "step", "field", "recorded", "now"}], "skipped": [{"file", "reason"}]}`. An invalid folder
    raises `ValueError` naming the file and field."""
    return json.loads(_virl.reproduce_demos(os.fspath(folder)))
