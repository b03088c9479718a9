"""The standard-geometry URDFs (`robots/urdf/standard/`) load in yourdfpy, a parser that does
not know `<capsule>`, and its forward kinematics equal ours (`virl fk`)."""

import json
import pathlib
import subprocess

import numpy as np
import pytest
import yourdfpy

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROBOTS = ["sawyer", "lbr_iisy", "human_arm"]


@pytest.mark.parametrize("name", ROBOTS)
def test_yourdfpy_loads_the_standard_urdf_and_agrees_on_forward_kinematics(virl_bin, name):
    robot = yourdfpy.URDF.load(str(ROOT / "robots/urdf/standard" / f"{name}.urdf"), load_meshes=False, build_scene_graph=True)
    joints = robot.actuated_joint_names
    rng = np.random.default_rng(len(name))
    for _ in range(5):
        q = []
        for j in joints:
            limit = robot.joint_map[j].limit
            lo, hi = max(limit.lower, -3.0), min(limit.upper, 3.0)
            q.append(float(rng.uniform(lo, hi)))
        ours = json.loads(subprocess.run(
            [str(virl_bin), "fk", name, "--joints", ",".join(repr(v) for v in q), "--json"],
            capture_output=True, text=True, check=True,
        ).stdout)
        robot.update_cfg(dict(zip(joints, q)))
        base_from_ee = robot.get_transform(frame_to=ours["ee_link"], frame_from=ours["frame"])
        np.testing.assert_allclose(base_from_ee[:3, 3], ours["ee"], atol=1e-9)
    # Every collision solid is standard geometry.
    kinds = {type(c.geometry.cylinder or c.geometry.sphere or c.geometry.box).__name__
             for link in robot.robot.links for c in link.collisions}
    assert kinds <= {"Cylinder", "Sphere", "Box"}, kinds


def test_yourdfpy_rejects_the_physics_urdfs_which_use_capsules():
    # Why the standard files exist: URDF has no <capsule>, which Rapier's loader reads.
    with pytest.raises(ValueError, match="capsule"):
        yourdfpy.URDF.load(str(ROOT / "robots/urdf/sawyer.urdf"), load_meshes=False)
