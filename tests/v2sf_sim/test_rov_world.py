"""The combined fish + ROV model: the fish's part is the fish alone, the vehicle is stable and obeys its limits."""

import mujoco
import numpy as np
import pytest

from loaders import load
from v2sf_sim.hydrodynamics import library
from v2sf_sim.rov.vehicle import BLUEROV2
from v2sf_sim.rov.world import CaptureSimulator, box_panels, combined_model
from v2sf_sim.simulator import FishSimulator
from v2sf_sim.twin import load_twin


@pytest.fixture(scope="module")
def asset_dir(tiny_dataset):
    fish_id = next(row["fish_id"] for row in load("assets", tiny_dataset))
    return load_twin(fish_id, tiny_dataset).require_asset()


def test_the_fish_part_of_the_combined_model_is_the_fish_alone(asset_dir):
    alone = FishSimulator(asset_dir, threads=1).model
    fish = combined_model(asset_dir)
    model = fish.model
    assert (fish.nv, fish.nu) == (alone.nv, alone.nu) and model.nv == alone.nv + 6 + 3 and model.nu == alone.nu + 6 + 3
    for name in ("body_mass", "body_inertia", "body_pos", "dof_armature", "jnt_range", "actuator_gainprm",
                 "actuator_biasprm", "actuator_ctrlrange"):
        size = {"body": alone.nbody, "dof": alone.nv, "jnt": alone.njnt, "actuator": alone.nu}[name.split("_")[0]]
        assert np.array_equal(getattr(model, name)[:size], getattr(alone, name)), name
    assert model.opt.timestep == alone.opt.timestep and model.opt.integrator == alone.opt.integrator


@pytest.mark.parametrize("compiled", [True, False])
def test_the_fish_swims_bit_identically_with_the_vehicle_far_away(asset_dir, compiled, monkeypatch):
    if not compiled:
        monkeypatch.setattr(library, "compiled", lambda: False)
    world, alone = CaptureSimulator(asset_dir, threads=1), FishSimulator(asset_dir, threads=1)
    world.place_vehicle(0, np.array([5.0, 0.0, 0.0]), 0.3, np.zeros(3))
    rng = np.random.default_rng(1)
    for _ in range(6):
        ctrl = rng.uniform(-0.4, 0.4, (1, alone.fish.nu))
        world.set_vehicle_controls(rng.uniform(-40, 50, (1, 6)), rng.uniform(-1, 1, (1, 3)))
        world.step(ctrl), alone.step(ctrl)
    fish_part, fish_alone = world.data[0], alone.data[0]
    assert np.array_equal(fish_part.qpos[:alone.model.nq], fish_alone.qpos)
    assert np.array_equal(fish_part.qvel[:alone.model.nv], fish_alone.qvel)
    assert not np.allclose(fish_part.qvel[alone.model.nv:], 0.0)  # the vehicle moved meanwhile


def test_random_vehicle_actions_do_not_blow_up(asset_dir):
    world = CaptureSimulator(asset_dir, n_envs=2, threads=1)
    rng = np.random.default_rng(2)
    blowups = 0
    for _ in range(150):  # 600 physics steps per environment; benchmarks/bench_rov.py runs 10,000 control steps
        world.set_vehicle_controls(rng.uniform(-41, 52, (2, 6)), rng.uniform(-3, 3, (2, 3)))
        blowups += world.step(rng.uniform(-0.8, 0.8, (2, world.fish.nu))).sum()
    assert blowups == 0 and all(np.isfinite(d.qpos).all() for d in world.data)


@pytest.mark.parametrize("speed_m_s", [0.6, 1.2, 3.0])
def test_a_basket_swept_sideways_into_the_fish_pushes_it_and_does_not_pass_through(asset_dir, speed_m_s):
    world = CaptureSimulator(asset_dir, threads=1)
    data, head = world.data[0], world.fish.bone_body_ids[0]
    start = data.subtree_com[head].copy()
    world.place_vehicle(0, np.zeros(3), 0.0, np.zeros(3))
    offset = data.site_xpos[world.basket_site] - data.xpos[world.hull_body]
    world.place_vehicle(0, start - offset + [0.0, 0.3, 0.0], 0.0, np.zeros(3))  # the basket 0.3 m to its left
    inner = BLUEROV2.basket_inner_m[1] / 2
    for _ in range(round(0.6 / speed_m_s * 30)):  # the basket's centre sweeps across the fish's start
        data.qvel[world.root_dof:world.root_dof + 6] = [0.0, -speed_m_s, 0.0, 0.0, 0.0, 0.0]
        assert not world.step(np.zeros((1, world.fish.nu))).any()
        relative = data.subtree_com[head] - data.site_xpos[world.basket_site]
        assert relative[1] < -inner * 0.5  # the fish's centre stays on the wall's far side
    assert data.subtree_com[head][1] - start[1] < -0.05  # pushed along (the wall reaches it after 0.17 m)


def test_only_the_basket_walls_touch_the_fish_bones(asset_dir):
    model = combined_model(asset_dir).model
    colliding = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)
                 if model.geom_contype[g] or model.geom_conaffinity[g]}
    alone = FishSimulator(asset_dir, threads=1).model
    basket = {f"rov_basket_wall_{i}" for i in range(5)}
    assert {name for name in colliding if model.geom_conaffinity[model.geom(name).id] == 2} == basket
    assert {name for name in colliding if model.geom_contype[model.geom(name).id] == 2} == {
        f"bone_{i:02d}" for i in range(alone.nbody - 1)}
    assert not alone.geom_contype.any() and not alone.geom_conaffinity.any()  # the fish alone collides with nothing


def test_full_thrust_reaches_a_top_speed_near_the_bluerov2s(asset_dir):
    from v2sf_sim.rov.tank import TankPreset

    world = CaptureSimulator(asset_dir, threads=1, tank=TankPreset(length_m=30.0))  # room for 8 s at full speed
    world.place_vehicle(0, np.array([-12.0, 2.0, 0.0]), 0.0, np.zeros(3))
    for _ in range(240):  # 8 s
        world.set_vehicle_controls(np.array([[BLUEROV2.thrust_forward_n] * 4 + [0.0, 0.0]]), np.zeros((1, 3)))
        world.step(np.zeros((1, world.fish.nu)))
    surge = world.data[0].qvel[world.root_dof:world.root_dof + 3]
    assert 0.8 < surge[0] < 1.6 and abs(surge[1]) < 1e-6  # spec: 1.5 m/s; the panel model's C_n = 1 gives ~1.1


def test_thrust_and_arm_targets_are_clipped_to_their_limits(asset_dir):
    world = CaptureSimulator(asset_dir, threads=1)
    world.set_vehicle_controls(np.full((1, 6), 1e3), np.full((1, 3), 10.0))
    data = world.data[0]
    assert np.allclose(data.ctrl[world.thrusters], BLUEROV2.thrust_forward_n)
    assert np.allclose(data.ctrl[world.arm_actuators], BLUEROV2.arm_range_rad)


def test_box_panels_cover_the_surface_and_cancel_out():
    half = np.array([0.2, 0.1, 0.05])
    centres, normals, areas = box_panels(half, np.zeros(3), per_edge=3)
    assert np.isclose(areas.sum(), 8 * (half[0] * half[1] + half[1] * half[2] + half[0] * half[2]))
    assert np.allclose((normals * areas[:, None]).sum(axis=0), 0.0)
    assert np.allclose(np.abs(centres).max(axis=0), half * [1, 1, 1])


def test_other_hydrodynamics_are_refused(asset_dir):
    with pytest.raises(ValueError, match="panel hydrodynamics only"):
        CaptureSimulator(asset_dir, hydrodynamics="reactive")


def test_the_vehicle_stops_at_the_tank_wall_and_the_fish_does_not_touch_it(asset_dir):
    from v2sf_sim.rov.tank import CAPTURE_TANK

    world = CaptureSimulator(asset_dir, threads=1)
    data = world.data[0]
    wall = CAPTURE_TANK.inner_half_m[1]
    world.place_vehicle(0, np.array([0.0, wall - 1.3, 0.0]), np.pi / 2, np.zeros(3))  # basket 0.45 m off +y wall
    for _ in range(90):  # 3 s of full surge
        world.set_vehicle_controls(np.array([[BLUEROV2.thrust_forward_n] * 4 + [0.0, 0.0]]), np.zeros((1, 3)))
        assert not world.step(np.zeros((1, world.fish.nu))).any()
    basket = data.site_xpos[world.basket_site]
    assert wall - 0.25 < basket[1] < wall  # pressed on the wall, not through it
    touching = {mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, g) for c in data.contact[:data.ncon]
                for g in (c.geom1, c.geom2)}
    assert any(name.startswith("tank_") for name in touching) and not any(n.startswith("bone_") for n in touching)
