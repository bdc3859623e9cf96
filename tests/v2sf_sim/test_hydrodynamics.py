"""The panel model against a direct computation on the mesh triangles, its caps, and inertia_box."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_sim.assets.synthetic import plan_asset
from v2sf_sim.hydrodynamics import PAPER_PANELS, PanelHydrodynamics, make_hydrodynamics, panels_from_mesh
from v2sf_sim.physics import load_fish_model


@pytest.fixture(scope="module")
def trout(tmp_path_factory):
    return plan_asset("brown_trout", 0.2, tmp_path_factory.mktemp("trout"))


def _drag_on(asset, velocity, preset=PAPER_PANELS):
    """Total drag force on the fish at rest pose translating at ``velocity`` (m/s), by the panel model."""
    fish = load_fish_model(asset)
    hydro = PanelHydrodynamics(fish, preset)
    data = mujoco.MjData(fish.model)
    data.qvel[:3] = velocity
    mujoco.mj_step1(fish.model, data)
    from v2sf_sim.hydrodynamics.panel import _panel_drag

    _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[fish.bone_body_ids[0]], data.qvel, hydro._body_ids,
                hydro._mass, hydro._inertia, hydro.panels.bone, hydro.panels.centre_m, hydro.panels.normal,
                hydro.panels.area_m2, hydro._coefficients, np.array([1e9, 1e9, fish.model.opt.timestep]),
                data.xfrc_applied)
    return data.xfrc_applied[fish.bone_body_ids, :3].sum(axis=0)


def test_panels_keep_the_skins_area_and_belong_to_bones(trout):
    fish = load_fish_model(trout)
    mesh = trimesh.load_mesh(fish.mesh_path)
    panels = panels_from_mesh(mesh, fish.bones)
    assert panels.area_m2.sum() == pytest.approx(mesh.area, rel=1e-9)
    assert set(np.unique(panels.bone)) == set(range(fish.n_bones))
    np.testing.assert_allclose(np.linalg.norm(panels.normal, axis=1), 1.0)
    assert len(panels.bone) <= fish.n_bones * PAPER_PANELS.sectors * PAPER_PANELS.slices_per_bone * PAPER_PANELS.lean_bins


def _triangle_drag(asset, velocity, crossflow=False):
    """The paper's drag summed over the skin's triangles (C_n = 1, C_t = 0.01); ``crossflow``: the normal term from
    the normal's part across the body axis (the bones lie along the canonical x axis at rest)."""
    mesh = trimesh.load_mesh(load_fish_model(asset).mesh_path)
    normals, areas = mesh.face_normals, mesh.area_faces
    pressing = normals * [0.0, 1.0, 1.0] if crossflow else normals
    v_n = pressing @ velocity
    v_t = velocity[None, :] - (normals @ velocity)[:, None] * normals
    return -0.5 * 1000 * (areas[:, None] * (np.abs(v_n)[:, None] * v_n[:, None] * pressing
                                            + 0.01 * np.linalg.norm(v_t, axis=1)[:, None] * v_t)).sum(axis=0)


VELOCITIES = st.tuples(*[st.floats(-0.3, 0.3)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3)


@settings(max_examples=15)
@given(VELOCITIES)
def test_translation_drag_matches_the_triangles_and_opposes_motion(trout, velocity):
    velocity = np.array(velocity)
    direct = _triangle_drag(trout, velocity)
    force = _drag_on(trout, velocity)
    assert force @ velocity < 0
    # merged panels: the normal term is quadratic in v.n, so merging triangles within 30 degrees around the axis and 15 degrees along it costs a few per cent
    np.testing.assert_allclose(force, direct, rtol=0.06, atol=0.03 * np.linalg.norm(direct))


@settings(max_examples=15)
@given(VELOCITIES)
def test_crossflow_drag_takes_the_normal_term_from_the_flow_across_the_body_only(trout, velocity):
    velocity = np.array(velocity)
    direct = _triangle_drag(trout, velocity, crossflow=True)
    crossflow = replace(PAPER_PANELS, crossflow=True)
    force = _drag_on(trout, velocity, crossflow)
    assert force @ velocity < 0
    np.testing.assert_allclose(force, direct, rtol=0.06, atol=0.03 * np.linalg.norm(direct))
    # gliding head first, only friction is left; the paper's panels add plate-like drag on the nose and tail
    glide = np.array([0.2, 0.0, 0.0])
    friction = _drag_on(trout, glide, replace(PAPER_PANELS, normal_coefficient=0.0))
    np.testing.assert_allclose(_drag_on(trout, glide, crossflow), friction, rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(_drag_on(trout, glide)) > 1.5 * np.linalg.norm(friction)


def test_speed_is_capped_relative_to_the_body_length(trout):
    fish = load_fish_model(trout)
    hydro = make_hydrodynamics("panel", fish)
    data = mujoco.MjData(fish.model)
    data.qvel[0] = 5.0 * fish.body_length_m
    hydro.physics_step(data)
    mujoco.mj_forward(fish.model, data)
    mujoco.mj_subtreeVel(fish.model, data)
    speed = np.linalg.norm(data.subtree_linvel[fish.bone_body_ids[0]]) / fish.body_length_m
    assert speed <= PAPER_PANELS.max_speed_bl_s + 1e-6


def test_both_models_slow_a_gliding_fish_and_inertia_box_is_native(trout):
    speeds = {}
    for name in ("panel", "inertia_box"):
        fish = load_fish_model(trout)
        hydro = make_hydrodynamics(name, fish)
        data = mujoco.MjData(fish.model)
        data.qvel[0] = 1.0 * fish.body_length_m
        for _ in range(240):
            hydro.physics_step(data)
        speeds[name] = data.qvel[0] / fish.body_length_m
        assert 0 < speeds[name] < 1.0
    assert load_fish_model(trout).model.opt.density == 0  # only inertia_box turns MuJoCo's own fluid on
    with pytest.raises(ValueError, match="unknown hydrodynamics"):
        make_hydrodynamics("potential_flow", load_fish_model(trout))


@pytest.mark.parametrize("name", ["panel", "inertia_box"])
def test_the_compiled_batch_path_steps_exactly_as_python(trout, name):
    fish = load_fish_model(trout)
    hydro = make_hydrodynamics(name, fish)
    rng = np.random.default_rng(4)
    fast, slow = [mujoco.MjData(fish.model) for _ in range(2)], [mujoco.MjData(fish.model) for _ in range(2)]
    for _ in range(5):
        ctrl = rng.uniform(-0.5, 0.5, (2, fish.model.nu))
        for data, c in zip(fast + slow, np.vstack([ctrl, ctrl])):
            data.ctrl[:] = c
        hydro.advance(fast, 4)
        for data in slow:
            for _ in range(4):
                hydro.physics_step(data)
    for a, b in zip(fast, slow):
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(a.qvel, b.qvel)


@pytest.mark.parametrize("name", ["panel", "inertia_box"])
def test_inactive_environments_are_left_alone(trout, name):
    fish = load_fish_model(trout)
    hydro = make_hydrodynamics(name, fish)
    data = [mujoco.MjData(fish.model) for _ in range(3)]
    for item in data:
        item.ctrl[:] = 0.3
    hydro.advance(data, 4, np.array([True, False, True]))
    assert np.all(data[1].qpos == fish.model.qpos0) and data[1].time == 0
    assert data[0].time > 0 and data[2].time > 0
    np.testing.assert_array_equal(data[0].qpos, data[2].qpos)


@pytest.mark.parametrize("name", ["panel", "inertia_box"])
def test_without_mujocos_library_advance_falls_back_to_python_steps(trout, name, monkeypatch):
    from v2sf_sim.hydrodynamics import library

    fish = load_fish_model(trout)
    hydro = make_hydrodynamics(name, fish)
    compiled, fallback = mujoco.MjData(fish.model), mujoco.MjData(fish.model)
    for data in (compiled, fallback):
        data.ctrl[:] = 0.2
    hydro.advance([compiled], 8)
    monkeypatch.setattr(library, "LIBRARY", None)
    hydro.advance([fallback, mujoco.MjData(fish.model)], 8, np.array([True, False]))
    np.testing.assert_array_equal(compiled.qpos, fallback.qpos)
