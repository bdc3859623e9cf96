"""The exported asset: files, masses, and an MJCF MuJoCo loads and that holds still."""

import json

import mujoco
import numpy as np
import pytest

from v2sf_data.synth import BODY_PLANS
from v2sf_sim.assets.export import MESH_GLB, MESH_STL, MJCF_FILE, SKELETON_FILE, write_asset
from v2sf_sim.assets.mjcf import body_mass_kg, fish_mjcf
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import choose_template, complete, first_chain
from v2sf_sim.assets.skeleton_loop import make_skeleton

STATIONS = np.linspace(0, 1, 101)


def asset(tmp_path, species="brown_trout", length=0.15):
    plan = BODY_PLANS[species]
    profiles = BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), length)
    skeleton = make_skeleton(profiles)
    path = write_asset(tmp_path, f"{species}_001", profiles, skeleton.bones, skeleton.template, skeleton.verification)
    return path, profiles, skeleton.bones


def test_files_and_report(tmp_path):
    path, profiles, bones = asset(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MESH_GLB, MESH_STL, MJCF_FILE, SKELETON_FILE])
    report = json.loads((tmp_path / SKELETON_FILE).read_text())
    assert len(report["bones"]) == len(bones) and report["verification"]["passed"] is True
    assert sum(bone["mass_kg"] for bone in report["bones"]) == pytest.approx(body_mass_kg(profiles))
    assert report["template"] == "salmon"


@pytest.mark.parametrize(("species", "length"), [("bluegill", 0.015), ("brown_trout", 0.15), ("catfish", 0.31)])
def test_mujoco_loads_it_and_it_holds_still_for_ten_seconds(tmp_path, species, length):
    path, profiles, bones = asset(tmp_path, species, length)
    model = mujoco.MjModel.from_xml_path(str(path))
    n_joints = len(bones) - 1
    assert model.nbody == len(bones) + 1 and model.nu == 3 * n_joints
    assert model.njnt == 1 + 3 * n_joints and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    np.testing.assert_allclose(model.jnt_range[1:], np.tile(np.radians([-45, 45]), (3 * n_joints, 1)))
    assert model.body_mass.sum() == pytest.approx(body_mass_kg(profiles), rel=1e-6)
    assert model.opt.timestep == pytest.approx(1 / 120) and np.all(model.opt.gravity == 0)
    data = mujoco.MjData(model)
    start = data.qpos.copy()
    for _ in range(1200):  # 10 s at 1/120 s, zero action
        mujoco.mj_step(model, data)
    assert np.abs(data.qpos - start).max() < 1e-9 and np.abs(data.qvel).max() < 1e-9


def test_a_single_bone_is_refused():
    plan = BODY_PLANS["catfish"]
    profiles = BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), 0.2)
    bones = complete(first_chain(profiles, choose_template(5.0)), profiles)
    with pytest.raises(ValueError, match="at least 2 bones"):
        fish_mjcf("catfish_001", bones[:1], profiles)
